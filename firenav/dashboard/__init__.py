"""The incident commander's live web dashboard (`firenav serve`): the building, the fire and every firefighter.

- `firenav.dashboard.incident`: a live simulated incident (N firefighters, each with an assistant).
- `firenav.dashboard.replay`: replays of recorded runs and benchmark episodes, chosen by id from a folder.
- `firenav.dashboard.hub`: the WebSocket hub (bounded per-client queues, latest state wins).
- `firenav.dashboard.app`: the FastAPI application (token auth off loopback).
- `firenav.dashboard.messages`: the wire format, built from `firenav.assist.schema`.
See docs/DASHBOARD.md.
"""
