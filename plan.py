"""Plan a guidewire route: ``python plan.py image=<file> source=[x,y] target=[x,y]`` (see conf/plan.yaml).

The same as the ``angionav-plan`` console script (:mod:`angionav.plan_cli`).
"""

from angionav.plan_cli import check_overrides, console, main, run  # noqa: F401  (run, check_overrides: tests)

if __name__ == "__main__":
    console()
