"""`grasp-eval sim`: predicted grasps executed in PyBullet scenes of test objects (the paper's Table III).

scene.py builds and renders a seeded scene (and draws the click that names an occluded target); methods.py
holds what proposes grasps (the cascade, its ablations, the peers, the random, heuristic and oracle baselines);
trials.py executes them, one attempt per scene, target retrievals (occluded) or clutter-removal rounds;
runner.py runs scenes in worker processes into a resumable run directory; report.py turns the trial records
into the tables and the JSON summary. docs/sim-eval.md describes it all.
"""
