"""The benchmark harness (`firenav bench`): protocol, episode runs, metrics and reports."""
