# The run's log: everything from INFO in <run dir>/allibot.log; the terminal shows the
# progress lines (written by allibot itself) and, of the logs, only warnings and errors.
version: 1
formatters:
  file:
    format: "[%(asctime)s][%(name)s][%(levelname)s] %(message)s"
  terminal:
    format: "allibot: %(levelname)s: %(name)s: %(message)s"
handlers:
  terminal:
    class: logging.StreamHandler
    formatter: terminal
    stream: ext://sys.stderr
    level: WARNING
  file:
    class: logging.FileHandler
    formatter: file
    filename: ${hydra.runtime.output_dir}/allibot.log
root:
  level: INFO
  handlers: [terminal, file]
disable_existing_loggers: false
