"""Tiny pythonfmu base class adding FMI 2.0 unit definitions to the modelDescription (test fixture)."""
from xml.etree.ElementTree import Element, SubElement

from pythonfmu import Fmi2Slave

#: unit name -> BaseUnit attributes
UNIT_DEFS = {
    "m": {"m": "1"},
    "ft": {"m": "1", "factor": "0.3048"},
    "s": {"s": "1"},
    "m/s": {"m": "1", "s": "-1"},
}


class UnitSlave(Fmi2Slave):
    """Fmi2Slave whose ``units`` dict (variable name -> unit) ends up in the modelDescription."""

    units: dict = {}

    def to_xml(self, model_options=dict()):  # noqa: B006 (pythonfmu signature)
        root = super().to_xml(model_options)
        used = sorted(set(self.units.values()))
        if used:
            defs = Element("UnitDefinitions")
            for name in used:
                unit = SubElement(defs, "Unit", {"name": name})
                SubElement(unit, "BaseUnit", UNIT_DEFS[name])
            root.insert(list(root).index(root.find("CoSimulation")) + 1, defs)
        for sv in root.find("ModelVariables"):
            real = sv.find("Real")
            if real is not None and sv.get("name") in self.units:
                real.set("unit", self.units[sv.get("name")])
        return root
