"""Write the figure data the notebooks read: ``python figures.py`` (see conf/figures.yaml).

The same as the ``angionav-figures`` console script (:func:`angionav.cli.figures`).
"""

from angionav.cli import figures as main

if __name__ == "__main__":
    main()
