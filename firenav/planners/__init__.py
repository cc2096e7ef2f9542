"""Path planners over the state graph (floor, row, col, heading) and the agents built on them.

graph (the state graph), searches (BFS, DFS, Dijkstra, A*), dstar_lite (D* Lite), risk (risk-aware costs),
oracle (space-time search over the actual future fire), follower (path -> actions), visibility ('observed'
fire), agents (the registered benchmark agents).
"""
