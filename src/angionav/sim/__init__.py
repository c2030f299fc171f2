"""Closed loop in simulation: a J-tip guidewire on the phantom's 3D tree (``wire``), fluoroscopy frames (``frames``),
a learned tip tracker (``tracker``), a route-following controller (``controller``) and the loop (``loop``).
The benchmark table is ``angionav.evaluation.closed_loop`` (``python evaluate.py table=closed_loop``)."""
