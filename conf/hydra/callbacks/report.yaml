# The sweep report (report.html, results.csv, plots/ in the multirun directory), written when
# a multirun ends. Chosen in conf/config.yaml; `hydra/callbacks=none` turns it off.
report:
  _target_: pipeline.report.callback.SweepReport
