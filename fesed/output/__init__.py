"""What a run writes: results folders and CSV (results.py), XDMF for ParaView (xdmf.py),
checkpoints (checkpoint.py)."""
