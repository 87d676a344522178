"""The paper's Section 3-4 study reproduced with the batch twin (issue 15, item 4).

``mgs paper --out docs/paper`` (:func:`mgs_twin.paper.study.run_paper`) runs
Yao et al. 2024's cases — the TVMS against crack depth (Fig. 8), gear-centre
vibration and DTE (Figs. 13-14), motor speed, torque and current (Figs.
15-17) at crack depths 0/25/50/75 %, PI against SMC — with
:func:`mgs_twin.lockstep.schedule.run_batch` (the same models and schedule as
a ROS run, no ROS), writes one PNG per figure and a page that gives each of
the paper's claims a verdict with the measured number, and a table of
variants of the assumptions the paper leaves open (load, speed-loop tuning,
eccentricity, transmission error).

Why a subpackage and not a script under ``studies/``: ``mgs paper`` is a verb
of the installed command, and the CLI and the tests import it; the study is a
new area (the paper's figures), so it gets its own subpackage (STYLE.md).
Pure: no rclpy.
"""
