//! Writes what was parsed as Rust code for `src/model.rs` to include: every
//! name the parser read becomes a path into shared-types, so a misread
//! name fails the build, and every size, offset and value comes from the
//! compiler (`size_of`, `offset_of!`, `as` casts), not from the parser.

use std::fmt::Write as _;

use crate::parse::{Const, Enum, FieldType, Module, Struct};

/// The body of `fn parsed() -> Parsed` for `modules` (file stem, items).
pub fn model(modules: &[(String, Module)]) -> String {
    let mut out = String::new();
    let mut structs = String::new();
    let mut enums = String::new();
    let mut consts = String::new();
    for (module, items) in modules {
        for s in &items.structs {
            structs.push_str(&structure(module, s));
        }
        for e in &items.enums {
            enums.push_str(&enumeration(module, e));
        }
        for c in &items.consts {
            consts.push_str(&constant(module, &format!("shared_types::{module}"), c));
        }
    }
    // Array lengths are written as in the source (`STATE_CAPACITY`,
    // `Stage::COUNT`): the glob imports resolve them as there.
    writeln!(
        out,
        "#[allow(unused_imports)]\n\
         use shared_types::{{*, device::*, messages::*, scene::*, stamps::*}};\n\n\
         /// The items of shared-types the build script read.\n\
         // Lengths are cast whatever integer type the source writes them in.\n\
         #[allow(clippy::unnecessary_cast)]\n\
         pub(crate) fn parsed() -> Parsed {{\n\
         Parsed {{\nstructs: vec![\n{structs}],\nenums: vec![\n{enums}],\nconsts: vec![\n{consts}],\n}}\n}}"
    )
    .ok();
    out
}

fn structure(module: &str, s: &Struct) -> String {
    let path = format!("shared_types::{module}::{}", s.name);
    let mut fields = String::new();
    for f in &s.fields {
        writeln!(
            fields,
            "FieldDef {{ name: {:?}, docs: {:?}, ty: {}, offset: core::mem::offset_of!({path}, {}), \
             rust_type: rust_type(|s: &{path}| &s.{}) }},",
            f.name,
            f.docs,
            field_type(&f.ty),
            f.name,
            f.name
        )
        .ok();
    }
    let mut consts = String::new();
    for c in &s.consts {
        consts.push_str(&constant(module, &path, c));
    }
    let (type_name, wire_type_name) = match &s.type_name {
        Some(name) => (
            format!("Some({name:?})"),
            format!(
                "Some(/* SAFETY: type_name only returns a static string. */ \
                 unsafe {{ <{path} as iceoryx2::prelude::ZeroCopySend>::type_name() }})"
            ),
        ),
        None => ("None".to_owned(), "None".to_owned()),
    };
    format!(
        "StructDef {{ name: {:?}, module: {module:?}, docs: {:?}, type_name: {type_name}, \
         wire_type_name: {wire_type_name}, size: core::mem::size_of::<{path}>(), \
         align: core::mem::align_of::<{path}>(), fields: vec![\n{fields}], consts: vec![\n{consts}] }},\n",
        s.name, s.docs
    )
}

fn field_type(ty: &FieldType) -> String {
    match ty {
        FieldType::Primitive(p) => match p.as_str() {
            "u32" => "Ty::U32".to_owned(),
            "u64" => "Ty::U64".to_owned(),
            _ => "Ty::F32".to_owned(),
        },
        FieldType::Struct(name) => format!("Ty::Struct({name:?})"),
        FieldType::Array(elem, len) => {
            format!(
                "Ty::Array(Box::new({}), ({len}) as usize)",
                field_type(elem)
            )
        }
    }
}

fn enumeration(module: &str, e: &Enum) -> String {
    let path = format!("shared_types::{module}::{}", e.name);
    let mut variants = String::new();
    for v in &e.variants {
        writeln!(
            variants,
            "VariantDef {{ name: {:?}, docs: {:?}, value: {path}::{} as u64, text: {} }},",
            v.name,
            v.docs,
            v.name,
            v.text
                .as_ref()
                .map_or("None".to_owned(), |t| format!("Some({t:?})"))
        )
        .ok();
    }
    format!(
        "EnumDef {{ name: {:?}, module: {module:?}, docs: {:?}, variants: vec![\n{variants}] }},\n",
        e.name, e.docs
    )
}

/// A constant of `module` at `owner` (the module's path, or a struct's).
fn constant(module: &str, owner: &str, c: &Const) -> String {
    let value = if c.is_str {
        format!("ConstValue::Str({owner}::{})", c.name)
    } else {
        format!("ConstValue::Int({owner}::{} as u64)", c.name)
    };
    format!(
        "ConstDef {{ name: {:?}, module: {module:?}, docs: {:?}, value: {value} }},\n",
        c.name, c.docs
    )
}
