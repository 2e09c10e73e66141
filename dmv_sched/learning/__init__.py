"""The learned surrogate: training data, MLP training (optional extra), ONNX inference.

The seed paper's contribution (Sec. III-IV): predict ``trace(P_i+)`` of a DMV update from
robot i's local information and one scalar per teammate, ``trace(P_j-)``, so that a robot can
rank its candidates (Algorithm 1) before asking any of them for its belief.

Run time (numpy + onnxruntime only; what the ROS agent and the offline engine import):

- :mod:`~dmv_sched.learning.features`: the feature sets (``paper16``, ``paper16+z``,
  ``los12``, and ``los_pc14`` for ``position_cov`` metadata), ``build_features`` for a robot's
  m candidates and its plain-float twin ``single_belief_builder``;
- :mod:`~dmv_sched.learning.surrogate`: ``Surrogate.load()`` (the shipped default in
  ``dmv_sched/models/``, or any .onnx with its .json model card), ``predict`` /
  ``predict_trace`` in one onnxruntime call, and ``single_belief_predictor()``, the robot's
  hot path (same model and features, preallocated buffers and an IOBinding);
- :mod:`~dmv_sched.learning.errors`: ``LearningError``.

Training (the ``train`` extra: scikit-learn, skl2onnx, onnx, matplotlib):

- :mod:`~dmv_sched.learning.datagen`: samples from UTIAS data (Sec. IV-A: random beliefs),
  or from the decisions of offline team runs (``source='engine'``), labeled by the core's DMV
  update;
- :mod:`~dmv_sched.learning.train`: the Table II pipeline, export, metrics, model card;
- :mod:`~dmv_sched.learning.sweep`, :mod:`~dmv_sched.learning.plots`: Figs. 5, 6 and 8;
- :mod:`~dmv_sched.learning.analysis`: operating covariance ranges, Bayes limit of R^2;
- ``dmv-sched train`` and ``dmv-sched sweep`` (:mod:`~dmv_sched.learning.cli_train`,
  :mod:`~dmv_sched.learning.cli_sweep`).

Results, commands and caveats: ``bench/RESULTS_learning.md``.
"""
