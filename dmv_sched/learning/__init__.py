"""The learned surrogate: training data, MLP training (optional extra), ONNX inference."""
