"""Viser dashboard: a live browser of sweeps and studies, cost plots and 3-D replays.

It only reads the database the workers write (`reader`), polls it in a background thread
(`poller`) and gives every browser tab its own state (`session`). `python -m
services.dashboard` starts it on 127.0.0.1:8080 by default.

A study of a built-in scenario or of a spec (`specs`: its tasks' fixed points, finish point
and bench drawn from the stored spec) shows a three-coordinate theta in the scene (box and
evaluated thetas) and a longer one as parallel coordinates in the study panel.
"""
