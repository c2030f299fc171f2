"""Segment angiograms: ``python segment.py input=<file or folder> output=<folder>`` (see conf/segment.yaml).

The same as the ``angionav-segment`` console script (:mod:`angionav.segment_cli`).
"""

from angionav.segment_cli import check_overrides, console, list_inputs, main, run, write_outputs  # noqa: F401

if __name__ == "__main__":
    console()
