# Probability of each of the paper's transforms; 0 switches one off (data.augment.elastic=0)
hflip: 0.5
vflip: 0.5
rotate90: 0.5
brightness_contrast: 0.5
blur: 0.2
noise: 0.2
gamma: 0.3
zoom: 0.3
shift: 0.3
elastic: 0.1
crop_resize: 0.3
