"""The lab's tools around the experiments: ``bench`` (the simulation loop's cost), ``sweep``
(many replay runs in parallel, with ``sweep_config`` and ``sweep_table``) and ``viewcheck``
(a recording replayed in rerun's web viewer in headless Chromium, screenshotted)."""
