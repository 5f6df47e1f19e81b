"""Import a STEP assembly in FreeCAD headless and print what it holds, as one JSON line.

Run with FreeCAD's own interpreter: ``freecadcmd cadgen/tools/freecad_import.py``
with the STEP path in the environment variable ``CADGEN_STEP``. FreeCAD 0.20
crashes after reading an assembly unless the Import preference
``UseLinkGroup`` is off, so it is set first.
"""

import json
import os

import FreeCAD  # noqa: N813 - FreeCAD's own module name
import Import

params = FreeCAD.ParamGet("User parameter:BaseApp/Preferences/Mod/Import")
params.SetBool("UseLinkGroup", False)
params.SetBool("UseBaseName", True)
path = os.environ["CADGEN_STEP"]
doc = FreeCAD.newDocument("check")
Import.insert(path, doc.Name)
solids = 0
names = []
groups = []
for obj in doc.Objects:
    shape = getattr(obj, "Shape", None)
    if obj.TypeId == "App::Part" or obj.TypeId.startswith("App::DocumentObjectGroup"):
        groups.append(obj.Label)
    elif shape is not None and not shape.isNull() and len(shape.Solids) > 0:
        solids += len(shape.Solids)
        names.append(obj.Label)
print("CADGEN_RESULT " + json.dumps({"version": ".".join(FreeCAD.Version()[:3]), "objects": len(doc.Objects),
                                     "solids": solids, "groups": groups, "names": names}))
