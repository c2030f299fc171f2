"""Evaluate training runs into result tables: ``python evaluate.py table=table1 runs='runs/table1_cpu/*/*'``.

The same as the ``angionav-evaluate`` console script (:func:`angionav.cli.evaluate`).
"""

from angionav.cli import evaluate as main

if __name__ == "__main__":
    main()
