"""The base of the sampled controllers, kept here for compatibility.

:class:`SampledController` and :class:`Parameter` live in :mod:`cosim.components.controller_base`
(public as ``cosim.SampledController`` and ``cosim.Parameter``): ``cosim`` does not
import ``controllers``.  The names below are the same objects.
"""

from cosim.components.controller_base import Parameter, SampledController, non_negative, positive

__all__ = ["Parameter", "SampledController", "positive", "non_negative"]
