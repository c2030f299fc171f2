# Batch segmentation: one 0/255 vessel mask PNG per image, at the image's own size.
#   python segment.py input=<image file or folder> output=<folder> [save_prob=true]
# A folder is read non-recursively (PNG, JPEG, TIFF, DICOM); a file that cannot be read prints a one-line
# error and the batch goes on; the exit status is 2 when any file failed.
defaults:
  - override hydra/job_logging: disabled   # no segment.log among the masks
  - _self_

input: null
output: outputs/segment
segmentation_run: models/arcade_scarunet   # shipped model folder, run directory or .ckpt (as plan.py)
device: cpu                 # cpu | cuda | auto
threshold: null             # mask = prob >= threshold; null: the model's own
input_size: null            # model grid side; null: the model's training size (native models: the image's own)
tile_size: null             # null: whole-image inference; else Gaussian-blended tiles of this side
runtime: torch              # torch | onnxruntime (CPU, about 2x faster: the model folder's model.onnx; 'bench' extra)
tta: none                   # none | flips (mean over 4 flips: 4x the time) | dihedral (8 symmetries of the square: 8x)
frame: null                 # frame of multi-frame files; null picks the darkest
save_prob: false            # also write the probability map
prob_format: png            # png (16-bit, prob * 65535) | npy (float32)
num_threads: null           # torch threads; null keeps torch's default

hydra:
  run:
    dir: ${output}
  output_subdir: null
  job:
    name: segment  # the job's log file is segment.log, whichever script started it
    chdir: false
