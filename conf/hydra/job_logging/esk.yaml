# esk's job logging: everything (INFO and up, MuJoCo/absl/OpenGL start-up lines included) goes to the run
# dir's esk.log; the console shows only warnings and errors (esk prints its own progress lines).
version: 1
formatters:
  simple:
    format: "[%(asctime)s][%(name)s][%(levelname)s] - %(message)s"
handlers:
  console:
    class: logging.StreamHandler
    formatter: simple
    level: WARNING
    stream: ext://sys.stderr
  file:
    class: logging.FileHandler
    formatter: simple
    filename: ${hydra.runtime.output_dir}/${hydra.job.name}.log
root:
  level: INFO
  handlers: [console, file]
disable_existing_loggers: false
