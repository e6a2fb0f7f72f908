"""The model as data: a netlist (nodes, elements, road inputs) plus its effects, and their realisation.

* :mod:`.netlist` - :class:`Model`, :class:`Node`, :class:`Element`, :class:`Input`;
* :mod:`.effects` - one module per physical effect the linear netlist lacks;
* :mod:`.realisation` - model + effects in three stages (linear, input, element), used by every command;
* :mod:`.assembly` - ``M, C, K, Bk, Bc`` of eq. (1);
* :mod:`.files` - strict YAML loading and saving.
"""

from moto_vib_ros.model.assembly import Matrices, assemble
from moto_vib_ros.model.files import (
    ModelConfigError,
    default_model_path,
    load_model,
    model_from_dict,
    model_to_dict,
    model_to_yaml,
    package_share,
    save_model,
)
from moto_vib_ros.model.netlist import STANDARD_GRAVITY, Element, Input, Model, Node

__all__ = ["STANDARD_GRAVITY", "Element", "Input", "Matrices", "Model", "ModelConfigError", "Node", "assemble",
           "default_model_path", "load_model", "model_from_dict", "model_to_dict", "model_to_yaml", "package_share",
           "save_model"]
