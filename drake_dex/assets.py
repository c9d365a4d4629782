"""Where the models live and how a Drake parser finds them (`package://drake_dex/...`)."""

from importlib import resources
from pathlib import Path

from pydrake.multibody.parsing import Parser
from pydrake.multibody.tree import ModelInstanceIndex

from drake_dex.objects import ObjectSpec, get_object, is_registered

HAND_URL = "package://drake_dex/hand/dlr_hand_ii.urdf"
ARM_URL = "package://drake_dex/arm/iiwa14.urdf"
TABLE_URL = "package://drake_dex/scenes/table.sdf"


def models_dir() -> Path:
    """The folder holding `package.xml` (the repository's `models/`, shipped in the wheel)."""
    path = Path(str(resources.files("drake_dex.models")))
    if not (path / "package.xml").is_file():
        raise FileNotFoundError(f"drake_dex models not found: {path / 'package.xml'} is missing")
    return path


def agent_folder(
    name_or_dir: str | Path, needs: tuple[str, ...] = ("agent.pt",), role: str = "agent"
) -> Path:
    """The folder of an agent: `name_or_dir` if it is a folder, else `models/agents/<name>`;
    an error, naming it as `role` (e.g. the config field), names the files in `needs` it
    lacks and lists the known agents."""
    folder = Path(name_or_dir)
    if not folder.is_dir():
        folder = models_dir() / "agents" / str(name_or_dir)
    missing = [name for name in needs if not (folder / name).is_file()]
    if missing:
        known = sorted(
            p.name for p in (models_dir() / "agents").iterdir() if (p / "agent.pt").is_file()
        )
        raise ValueError(
            f"{role} {str(name_or_dir)!r} not found ({folder} has no {', '.join(missing)}); "
            f"known agents: {', '.join(known) or 'none'}"
        )
    return folder


def sims_dir() -> Path:
    """The repository's scenario folder `sims/` (a source checkout or editable install)."""
    path = Path(__file__).resolve().parent.parent / "sims"
    if not path.is_dir():
        raise FileNotFoundError(
            f"scenario folder {path} not found (sims/ ships with the repository)"
        )
    return path


def ConfigureParser(parser: Parser) -> None:
    """Registers the `drake_dex` package so `package://drake_dex/...` URLs resolve."""
    package_map = parser.package_map()
    if not package_map.Contains("drake_dex"):
        package_map.AddPackageXml(str(models_dir() / "package.xml"))


def object_url(name: str) -> str:
    """`package://` URL of a registered object's model file."""
    get_object(name)  # raises with the list of known objects
    return f"package://drake_dex/objects/{name}.sdf"


def add_object(
    parser: Parser, spec: ObjectSpec, model_name: str | None = None
) -> ModelInstanceIndex:
    """Adds an object: the shipped file for a registered, unmodified object, else its SDF text.

    Args:
        parser: A parser configured with `ConfigureParser`.
        spec: The object.
        model_name: Model instance name (default: the object's name); must be unique.
    """
    ConfigureParser(parser)
    name = model_name or spec.name
    if parser.plant().HasModelInstanceNamed(name):
        raise ValueError(f"model instance name {name!r} is already in the plant")
    renaming = parser.GetAutoRenaming()
    parser.SetAutoRenaming(True)
    if is_registered(spec):
        (instance,) = parser.AddModels(url=object_url(spec.name))
    else:
        (instance,) = parser.AddModelsFromString(spec.sdf(), "sdf")
    parser.SetAutoRenaming(renaming)
    if parser.plant().GetModelInstanceName(instance) != name:
        parser.plant().RenameModelInstance(instance, name)
    return instance
