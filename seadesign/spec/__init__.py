"""Stage 1, the input: the spec file's format, safe loading and validation.

Owns: the spec format (``spec_format``: joints, observer, design region, disturbance bounds;
one definition that validates and prints the JSON Schema), its validation and the frozen spec
(``spec``), the schema combinators it is written in (``schema``; C names in ``identifiers``), the
simulation sections (``scenarios``: robot, actual plant, sensors, scenarios; their cross-field
rules in ``simulation_checks``), URDF robots (``urdf``, reading the file in ``urdf_tree``, its
frames in ``urdf_frames``, what each joint moves in ``urdf_bodies``), safe YAML reading
(``loading``) and the reference signals a scenario asks for (``references``).

May import: the shared top-level modules (``seadesign.errors``, ``seadesign.outputs``,
``seadesign.results``) only.
"""
