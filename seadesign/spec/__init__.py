"""Stage 1, the input: the spec file's format, safe loading and validation.

Owns: the spec format (``spec``: joints, observer, design region, disturbance bounds; one
definition that validates and prints the JSON Schema), the schema combinators it is written in
(``schema``), the simulation sections (``scenarios``: robot, actual plant, sensors, scenarios),
safe YAML reading (``loading``) and the reference signals a scenario asks for (``references``).

May import: the shared top-level modules (``seadesign.errors``, ``seadesign.outputs``,
``seadesign.results``) only.
"""
