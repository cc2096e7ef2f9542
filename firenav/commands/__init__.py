"""Command-line sub-commands that sit on top of every other package (`firenav plan ...`, `firenav demo`).

`firenav/cli.py` wires them (and each package's own cli.py) into the `firenav` command. `train.py` is
`firenav train`: it certifies episodes with bench, so it sits here rather than in agents/ (a command never sits
below what it calls). Code here may import any package; nothing below imports it.
"""
