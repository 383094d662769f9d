"""``python -m rplang`` is the ``rp`` command."""

from rplang.cli import entry

entry()
