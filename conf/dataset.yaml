# `esk dataset build RUN_DIR... out=DIR`: recorded runs (esk collect) -> a LeRobotDataset v3.0 directory.
runs: []             # run or sweep dirs (positional arguments land here)
out: null            # the dataset directory
fps: 25              # control rate of the dm_control manipulation tasks (0.04 s a step)
language: false      # lerobot's language_persistent column (subtask + plan rows); lerobot 0.4.x cannot read it
memory: true         # with language: memory rows on memory tasks (what the loop remembered: a cue's zone, a start place)
codec: libx264       # camera videos: libx264 | mpeg4 | libsvtav1
pix_fmt: yuv420p     # yuv420p (lerobot's) | yuv444p: full colour resolution (a vision actor's small objects keep their colour)
data_file_mb: 100    # roll data/*.parquet files over at this size
progress: null       # rich progress bars; false: none
hydra:
  job: {name: esk-dataset, chdir: false}
