"""Command-line sub-commands that sit on top of every other package (`firenav plan ...`, `firenav demo`).

`firenav/cli.py` wires them (and `bench/cli.py`, `agents/cli.py`) into the `firenav` command. Code here may
import any package; nothing below imports it.
"""
