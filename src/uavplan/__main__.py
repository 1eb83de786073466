"""``python -m uavplan``: the command line."""

from .cli import app

app(prog_name="uavplan")
