"""The DAG's stage functions, one layer above the domain code (roads, suspension, control, vision): each reads its
declared inputs, calls the domain code, writes its outputs atomically and records one MLflow run. dag.py names
them; nothing below this layer imports them."""
