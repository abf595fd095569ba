"""Group representations: the contract every stage, action and adapter speaks.

One vocabulary, with a text form that round-trips (``parse_rep(str(rep))`` has the same matrices),
in the spirit of e3nn's ``Irreps``. The rooms, lowest first (none imports a higher one):

* :mod:`.base`: :class:`Representation` (dense float64 orthogonal matrices), :func:`trivial`,
  :func:`regular`, :func:`vector`, :func:`direct_sum`, :func:`tensor`;
* :mod:`.wigner`: real Wigner-D matrices for any degree (e3nn's basis);
* :mod:`.o3`, :mod:`.planar`, :mod:`.symmetric`, :mod:`.products`: the irreps of SO(3)/O(3)
  (parity), D_N/O(2), the sign of S_n, outer products and E(n) pull-backs;
* :mod:`.irreps`: :func:`irrep`, one constructor for every group;
* :mod:`.parse`: :func:`parse_rep`, text -> representation (e3nn ``Irreps`` strings included).

>>> from eqcheck.groups import C
>>> rho = 2 * trivial(C(8)) + irrep(C(8), 1) + regular(C(8))
>>> str(rho), rho.dim
('C8: 2*trivial+irrep(1)+regular', 12)
>>> parse_rep(str(rho)).dim
12
"""

from eqcheck.representations.base import Representation, direct_sum, regular, tensor, trivial, vector
from eqcheck.representations.irreps import irrep
from eqcheck.representations.parse import parse_rep
from eqcheck.representations.products import outer, pullback
from eqcheck.representations.symmetric import sign
from eqcheck.representations.wigner import wigner_d

__all__ = ["Representation", "trivial", "regular", "irrep", "vector", "direct_sum", "tensor", "parse_rep",
           "outer", "pullback", "sign", "wigner_d"]
