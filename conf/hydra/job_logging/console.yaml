# The job's log goes to the console only: experiments/biaxial.py adds the run folder's
# biaxial.log itself once it holds the folder's lock (Hydra's default file handler would open
# the log of a folder another process may own).
version: 1
formatters:
  simple:
    format: '[%(asctime)s][%(name)s][%(levelname)s] - %(message)s'
handlers:
  console:
    class: logging.StreamHandler
    formatter: simple
    stream: ext://sys.stdout
root:
  level: INFO
  handlers: [console]
disable_existing_loggers: false
