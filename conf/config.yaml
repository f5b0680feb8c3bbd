# allibot: the composed experiment. Override any key on the command line,
# e.g. `python -m allibot mode=evaluate terrain=slip slope=-5`.
defaults:
  - base_config
  - robot: allibot
  - terrain: rough
  - gait: trot
  - backend: mujoco
  - optimizer: ei_plus
  - _self_
  - experiment: null    # a study preset from conf/experiment/ (experiment=slope_study ...)
  - override hydra/job_logging: allibot   # library chatter to <run dir>/allibot.log, not the terminal

mode: optimize        # optimize | evaluate | calibrate
seed: 0
slope: 0.0            # degrees, uphill positive; |slope| <= 15
resume: null          # a run directory to continue (mode=optimize)
tracking:
  uri: sqlite:///${allibot.launch_dir:}/outputs/mlflow.db   # the embedded store; or an MLflow server URL
  experiment: allibot

hydra:
  callbacks:
    allibot_sweep:
      _target_: hydra_plugins.allibot_plugins.sweep_callback.SweepCallback
  help:
    app_name: allibot
    template: |-
      allibot: tune the Alli-bot's gait by Bayesian optimization, in simulation and on the robot.

      Usage: python -m allibot [group=option ...] [key=value ...]   (-m for a sweep)

        mode=optimize            run one Bayesian optimization (default)
        mode=evaluate            run gait.params optimizer.repeats times and report the speeds
        mode=calibrate           fit the simulator's physics to measured speeds (calibrate.data=<run dir | CSV>)
        calibration=<file>       apply a calibrated.yaml written by mode=calibrate
        slope=<deg>              ground slope, uphill positive, |slope| <= 15
        seed=<int>               seeds start jitter and the optimizer
        gait.params.<name>=<v>   A_H, A_K, A_B (deg), T (s), phase_lag, body_phase
        optimizer.repeats=<n>    runs averaged per point
        optimizer.objectives=[speed,cost_of_transport]   the front of speed and cost of transport
        optimizer.context=slope  one GP across slopes, a confirmed gait per slope
        evaluate.from_run=<dir>  with mode=evaluate: the gait a contextual run recommends at slope

      Examples:
        python -m allibot mode=evaluate terrain=slip slope=-5 optimizer.repeats=2
        python -m allibot optimizer.max_evaluations=20

      == Config groups (base_* are the typed schemas behind each group) ==
      $APP_CONFIG_GROUPS
      Show the composed config with --cfg job; Hydra's own options with --hydra-help.
  run:
    dir: ${allibot.launch_dir:}/outputs/${now:%Y-%m-%d}/${now:%H-%M-%S}_${mode}
  sweep:
    # Absolute (the folder the command ran in): launchers may run jobs elsewhere (Ray, Slurm).
    dir: ${allibot.launch_dir:}/outputs/multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${hydra.job.num}
  job:
    chdir: false
