"""The procedural generator of ALFRED-format tasks (the embedded default dataset).

    from stages.world.procgen import GenerateParams, generate
    info = generate(GenerateParams(n_train=100, n_valid=20, seed=0), Path("data/generated"))
"""

from stages.world.procgen.generate import GeneratedInfo, generate
from stages.world.procgen.params import GenerateParams

__all__ = ["GenerateParams", "GeneratedInfo", "generate"]
