//! The module's tables: the services of the graph, the task catalog, and
//! Rust's layouts with the import-time check against them.

use std::fmt::Write as _;

use shared_types::tasks::Field;

use super::{REGENERATE, SERVICES_MODULE, py_str};
use crate::contract::Contract;
use crate::docs::{docstring, upper_snake};
use crate::model::ConstValue;

/// The `services` namespace, `ServiceSpec` and `SERVICES`.
pub fn services(contract: &Contract) -> String {
    let mut out = String::from(
        "\n\nclass services:  # noqa: N801 (shared_types::services, by its name)\n    \
         \"\"\"The names of the iceoryx2 services; each data service `X` has its event\n    \
         service `X + EVENT_SUFFIX`, notified after each send.\"\"\"\n",
    );
    for c in contract
        .consts
        .iter()
        .filter(|c| c.module == SERVICES_MODULE)
    {
        if let ConstValue::Str(value) = c.value {
            write!(
                out,
                "\n    {} = {}\n{}",
                c.name,
                py_str(value),
                docstring(c.docs, 4)
            )
            .ok();
        }
    }
    out.push_str(
        "\n\nclass ServiceSpec(NamedTuple):\n    \
         \"\"\"A data service of the process graph (shared_types::graph).\"\"\"\n\n    \
         name: str\n    \"\"\"Its iceoryx2 service name.\"\"\"\n    \
         type_name: str\n    \"\"\"The iceoryx2 type name of its message.\"\"\"\n    \
         message: type\n    \"\"\"The mirror of its message.\"\"\"\n    \
         publisher: str\n    \"\"\"The role that publishes it.\"\"\"\n    \
         co_publishers: Tuple[str, ...]\n    \"\"\"Roles that may publish it too.\"\"\"\n    \
         notifies: bool\n    \
         \"\"\"Whether each send is notified on its event service (else: poll).\"\"\"\n    \
         history_size: int\n    \
         \"\"\"Samples its publishers keep for subscribers that connect later.\"\"\"\n\n\n\
         SERVICES: Dict[str, ServiceSpec] = {\n    spec.name: spec\n    for spec in (\n",
    );
    for s in &contract.services {
        let spec = s.spec;
        let co: Vec<String> = spec
            .co_publishers
            .iter()
            .map(|r| py_str(r.name()))
            .collect();
        out.push_str(&call(
            "ServiceSpec",
            &[
                ("name", py_str(spec.name)),
                ("type_name", py_str(spec.type_name)),
                ("message", s.message.to_owned()),
                ("publisher", py_str(spec.publisher.name())),
                ("co_publishers", tuple(&co)),
                ("notifies", py_bool(spec.notifies)),
                ("history_size", spec.history_size().to_string()),
            ],
        ));
    }
    out.push_str("    )\n}\n\"\"\"Every data service of the graph, by name.\"\"\"\n");
    out
}

/// `name(key=value, ...)` as an item of a tuple at 8 spaces.
fn call(name: &str, args: &[(&str, String)]) -> String {
    let mut out = format!("        {name}(\n");
    for (key, value) in args {
        writeln!(out, "            {key}={value},").ok();
    }
    out.push_str("        ),\n");
    out
}

/// A Python tuple of `items` (already literals).
fn tuple(items: &[String]) -> String {
    match items {
        [] => "()".to_owned(),
        [one] => format!("({one},)"),
        many => format!("({})", many.join(", ")),
    }
}

fn py_bool(value: bool) -> String {
    if value { "True" } else { "False" }.to_owned()
}

/// `items` (`key: value` pairs, already literals) as a dict at `indent`
/// spaces: on one line when it fits 99 columns after `prefix`.
pub fn dict(prefix: &str, items: &[String], indent: usize) -> String {
    let line = format!("{{{}}}", items.join(", "));
    if prefix.len() + line.len() + 2 <= 99 {
        return line;
    }
    let pad = " ".repeat(indent + 4);
    let body: String = items.iter().map(|i| format!("{pad}{i},\n")).collect();
    format!("{{\n{body}{}}}", " ".repeat(indent))
}

/// A task's fields as the value of a keyword argument at 12 spaces.
fn fields(fields: &[Field]) -> String {
    let items: Vec<String> = fields
        .iter()
        .map(|f| {
            format!(
                "TaskField({}, {}, {}, {})",
                py_str(f.name),
                f.start,
                f.len,
                py_bool(f.scene)
            )
        })
        .collect();
    argument_tuple(&items)
}

/// `items` as a tuple that is the value of a keyword argument at 12
/// spaces: one item per line when it is long.
fn argument_tuple(items: &[String]) -> String {
    let line = tuple(items);
    if line.len() <= 70 {
        return line;
    }
    let body: String = items
        .iter()
        .map(|i| format!("                {i},\n"))
        .collect();
    format!("(\n{body}            )")
}

/// `TaskField`, `TaskSpec` and `TASKS`.
pub fn tasks(contract: &Contract) -> String {
    let mut out = String::from(
        "\n\nclass TaskField(NamedTuple):\n    \
         \"\"\"A named range of an observation or action vector.\"\"\"\n\n    \
         name: str\n    start: int\n    len: int\n    \
         scene: bool\n\n\n\
         class TaskSpec(NamedTuple):\n    \
         \"\"\"A task of the catalog (shared_types::tasks): what each index means.\"\"\"\n\n    \
         id: TaskId\n    name: str\n    observation_dim: int\n    action_dim: int\n    \
         observation: Tuple[TaskField, ...]\n    action: Tuple[TaskField, ...]\n    \
         phases: Tuple[str, ...]\n    simulated: bool\n\n\n\
         TASKS: Dict[TaskId, TaskSpec] = {\n    task.id: task\n    for task in (\n",
    );
    for t in contract.tasks {
        let phases: Vec<String> = t.phases.iter().map(|p| py_str(p)).collect();
        out.push_str(&call(
            "TaskSpec",
            &[
                (
                    "id",
                    format!("TaskId.{}", upper_snake(&format!("{:?}", t.id))),
                ),
                ("name", py_str(t.name)),
                ("observation_dim", t.observation_dim.to_string()),
                ("action_dim", t.action_dim.to_string()),
                ("observation", fields(t.observation)),
                ("action", fields(t.action)),
                ("phases", argument_tuple(&phases)),
                ("simulated", py_bool(t.simulated)),
            ],
        ));
    }
    out.push_str("    )\n}\n\"\"\"The task catalog, by task.\"\"\"\n");
    out
}

const CHECK: &str = r#"

class LayoutMismatch(ImportError):
    """A mirror's ctypes layout is not the one Rust reported."""


_PRIMITIVES = {ctypes.c_uint32: "u32", ctypes.c_uint64: "u64", ctypes.c_float: "f32"}


def rust_type(ctype: type) -> str:
    """The Rust name of a mirror's field type (``[f32; 64]``, ``StageStamps``)."""
    if issubclass(ctype, ctypes.Array):
        return f"[{rust_type(ctype._type_)}; {ctype._length_}]"
    if issubclass(ctype, ctypes.Structure):
        return ctype.__name__
    return _PRIMITIVES.get(ctype, ctype.__name__)


def check_layouts(
    layouts: Dict[str, Tuple[int, int, Dict[str, Tuple[int, str]]]] = RUST_LAYOUTS,
    mirrors: Optional[Dict[str, type]] = None,
) -> None:
    """Raises ``LayoutMismatch`` unless every mirror has Rust's size,
    alignment, fields, field offsets and field types (run at import)."""
    mirrors = MIRRORS if mirrors is None else mirrors
    for name, (size, align, fields) in layouts.items():
        mirror = mirrors[name]
        ours = dict(mirror._fields_)
        found = [("size", ctypes.sizeof(mirror), size)]
        found.append(("alignment", ctypes.alignment(mirror), align))
        found.append(("fields", list(ours), list(fields)))
        for field, (offset, rust) in fields.items():
            if field in ours:
                found.append((f"offset of {field}", getattr(mirror, field).offset, offset))
                found.append((f"type of {field}", rust_type(ours[field]), rust))
        for what, in_ctypes, in_rust in found:
            if in_ctypes != in_rust:
                raise LayoutMismatch(
                    f"{name}: {what} is {in_ctypes} in ctypes, {in_rust} in Rust; "
                    f"regenerate with `REGENERATE`"
                )


check_layouts()
"#;

/// `MIRRORS`, `RUST_LAYOUTS` and the check that runs at import.
pub fn layouts(contract: &Contract) -> String {
    let mut out = String::from("\n\nMIRRORS: Dict[str, type] = {\n");
    for s in &contract.structs {
        writeln!(out, "    {}: {},", py_str(s.name), s.name).ok();
    }
    out.push_str(
        "}\n\"\"\"Every mirror, by its Rust name.\"\"\"\n\n\
         # size_of, align_of, and offset_of! and the type name of each field, of every\n\
         # struct, from the compiler.\n\
         RUST_LAYOUTS: Dict[str, Tuple[int, int, Dict[str, Tuple[int, str]]]] = {\n",
    );
    for s in &contract.structs {
        let offsets: Vec<String> = s
            .fields
            .iter()
            .map(|f| {
                format!(
                    "{}: ({}, {})",
                    py_str(f.name),
                    f.offset,
                    py_str(&f.rust_type)
                )
            })
            .collect();
        let prefix = format!("    {}: ({}, {}, ", py_str(s.name), s.size, s.align);
        writeln!(out, "{prefix}{}),", dict(&prefix, &offsets, 4)).ok();
    }
    out.push_str("}\n");
    out.push_str(&CHECK.replace("REGENERATE", REGENERATE));
    out
}
