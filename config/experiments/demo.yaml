# The README's main job (`puma_experiment demo`): admittance control on the circle, thesis gains.
groups:
  - name: demo_circle_admittance
    title: "Admittance control on the circle (thesis figs. 5.38-5.43)"
    drawn_path: true
    scenario: scenarios/circle.yaml
    algorithms: [admittance]
