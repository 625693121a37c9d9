"""``python -m ocp_hand``: the ``ocp-hand`` command."""

from .cli import run

run()
