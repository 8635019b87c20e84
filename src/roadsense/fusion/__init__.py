"""Camera and response fused along the route: the filter (filter.py) and the route study (route.py)."""
