"""The compiled model every kernel reads, by field name: the world, the responders' step
table by state code and the sensor's reach, built once per episode setup; and the one kernel
that predicts a belief's responder states a step on."""

from __future__ import annotations

from planners.model.predict import predict_segment
from planners.model.tables import Model, Reach, Steps, World, compile_model

__all__ = ["Model", "Reach", "Steps", "World", "compile_model", "predict_segment"]
