"""The kernel library: RBF, linear, polynomial (PK, IPK), MPK, SED-MPK, vertical
rescaling, and sums and products of all of them (``k1 + k2``, ``k1 * k2``)."""

from robogp.models.kernels.base import Kernel, Product, Sum, kernel_from_spec, positive
from robogp.models.kernels.linear import Constant, Linear
from robogp.models.kernels.mpk import MPK
from robogp.models.kernels.polynomial import IPK, PK
from robogp.models.kernels.rbf import RBF
from robogp.models.kernels.rescaling import VerticalRescaling
from robogp.models.kernels.sedmpk import SEDMPK

__all__ = ["Kernel", "Sum", "Product", "kernel_from_spec", "positive", "RBF", "Linear",
           "Constant", "PK", "IPK", "MPK", "SEDMPK", "VerticalRescaling"]
