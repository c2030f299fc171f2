_target_: angionav.optim.warmup_cosine
_partial_: true
warmup_fraction: 0.05
min_lr_ratio: 0.01
