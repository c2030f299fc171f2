# Data roots, relative to the repository root (the shared data sit beside it); override per machine:
#   python train.py data=arcade paths.arcade=/data/arcade
arcade: ../shared/data/arcade
cimat80: ../shared/data/cimat_angios80
cache: data/cache
