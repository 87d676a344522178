# mgs up examples/bringup_pi.yaml: the twin with the ordinary timer-driven PI
# controller in the loop (in place of the twin's own), and the subscription-driven
# one beside it as an observer whose command is remapped away from the twin.
scenario: default
overrides: {duration_s: 1.0}
startup_timeout_s: 30
nodes:
  - name: pi
    command: [python3, sim_time_pi_timer.py]
    replaces: controller
    node: pi_speed_controller
    params: {crossover: 20.0}
  - name: observer
    command: [python3, sim_time_pi_subscriber.py]
    node: pi_speed_controller_sub
    remaps: {/mgs/controller/command: /observer/command}
