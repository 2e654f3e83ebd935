"""Model types: the registry from ``[model] type`` to a model, and a per-process model cache.

``parse_model(model_sections, source)`` validates the model sections of a study file and returns
a :class:`ModelSpec` (plain, picklable data; nothing is built). ``get_model(spec)`` builds the
model once per process and keeps it (building the container meshes and smooths its wall).
``ModelRef(spec)`` is the picklable black box that worker processes evaluate through.

To add a model type: a module with ``parse(model_sections, source, type) -> config`` (a config
with a ``variables`` attribute) and ``build(config) -> Model``, and one line in ``MODEL_TYPES``
(docs/architecture.md, "Where to add things").
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import Any

from pdemesh.errors import InputError
from pdemesh.models.schema import Constraint, Output, Schema
from pdemesh.studyfile import model_key


@dataclass(frozen=True)
class ModelType:
    name: str
    module: str  # provides parse() and build()
    summary: str


MODEL_TYPES: dict[str, ModelType] = {
    t.name: t for t in (
        ModelType("container", "pdemesh.container", "the yogurt container of the paper"),
        ModelType("quadratic", "pdemesh.models.analytic", "analytic test model: a quadratic"),
        ModelType("hs071", "pdemesh.models.analytic", "analytic test model: Hock-Schittkowski 71"),
    )
}
DEFAULT_TYPE = "container"


@dataclass(frozen=True)
class ModelSpec:
    """A validated model: its type, configuration and key (the hash of its sections)."""

    type: str
    config: Any
    key: str
    variant: str = ""  # an override that changes how, not what, is computed (e.g. --ccx)

    @property
    def variables(self):
        return self.config.variables

    @property
    def names(self) -> list[str]:
        return self.config.variables.names


def model_type(model_sections: dict, source: str) -> ModelType:
    model = model_sections.get("model")
    name = model.get("type", DEFAULT_TYPE) if isinstance(model, dict) else DEFAULT_TYPE
    if name not in MODEL_TYPES:
        raise InputError(f"unknown model type {name!r}; valid: {', '.join(MODEL_TYPES)}",
                         source=source, key="model.type")
    return MODEL_TYPES[name]


def parse_model(model_sections: dict, source: str) -> ModelSpec:
    """Validate the model sections (nothing is built)."""
    mt = model_type(model_sections, source)
    module = importlib.import_module(mt.module)
    config = module.parse(model_sections, source, mt.name)
    return ModelSpec(mt.name, config, model_key(model_sections))


_BUILT: dict[str, Any] = {}


def get_model(spec: ModelSpec):
    """The model of ``spec``, built once per process."""
    cache = f"{spec.key}|{spec.variant}"
    model = _BUILT.get(cache)
    if model is None:
        module = importlib.import_module(MODEL_TYPES[spec.type].module)
        model = _BUILT[cache] = module.build(spec.config)
    return model


class ModelRef:
    """Picklable black box: ``ref(x)`` evaluates the spec's model (built once per process)."""

    def __init__(self, spec: ModelSpec):
        self.spec = spec

    def model(self):
        return get_model(self.spec)

    def __call__(self, x, base=None):
        return get_model(self.spec).evaluate(x, base=base)

    def group(self, xs, base):
        """The model's ``evaluate_group``: FD probes of one base point in one call."""
        return get_model(self.spec).evaluate_group(xs, base)

    def evaluate_gradient(self, x):
        """The model's ``evaluate_gradient``: values and exact gradients at x."""
        return get_model(self.spec).evaluate_gradient(x)


__all__ = ["MODEL_TYPES", "Constraint", "ModelRef", "ModelSpec", "ModelType", "Output", "Schema",
           "get_model", "model_type", "parse_model"]
