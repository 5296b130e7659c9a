//! The uniform-curvature inextensible shell model (paper sections 3–4). Pure: no I/O.
