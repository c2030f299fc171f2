"""Train a model: ``python train.py model=scarunet ablation=no_simam`` (see conf/train.yaml).

The same as the ``angionav-train`` console script (:func:`angionav.cli.train`).
"""

from angionav.cli import train as main

if __name__ == "__main__":
    main()
