//! The contract the mirrors describe, checked before anything is written:
//! every service of the graph has its message among the parsed structs,
//! and the C layout of every parsed struct (what ctypes will compute from
//! the fields) is the one the compiler gave it.

use shared_types::Stage;
use shared_types::graph::{ServiceId, ServiceSpec};
use shared_types::tasks::{CATALOG, TaskSpec};

use crate::model::{ConstDef, EnumDef, Parsed, StructDef, Ty};

/// Why no mirrors can be generated.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ContractError {
    /// A field names a struct the build script did not read.
    #[error("{owner}.{field} is of type {name}, which is no #[repr(C)] struct of shared-types")]
    UnknownStruct {
        /// The struct with the field.
        owner: &'static str,
        /// The field.
        field: &'static str,
        /// The type it names.
        name: &'static str,
    },
    /// The C layout of the parsed fields is not the compiler's.
    #[error("{what} of {name} is {c} in C from the parsed fields, {rust} in Rust")]
    Layout {
        /// The struct (and field).
        name: String,
        /// Which figure: offset, size or alignment.
        what: &'static str,
        /// From the parsed fields.
        c: usize,
        /// From the compiler.
        rust: usize,
    },
    /// A field's type as parsed is not the compiler's.
    #[error("{owner}.{field} is {parsed} as parsed, {rust} in Rust")]
    FieldType {
        /// The struct.
        owner: &'static str,
        /// The field.
        field: &'static str,
        /// As parsed.
        parsed: String,
        /// As the compiler names it.
        rust: String,
    },
    /// No parsed struct carries the type name of a service's message.
    #[error("service {service}: no #[repr(C)] struct has type_name(\"{type_name}\")")]
    NoMessage {
        /// The service.
        service: &'static str,
        /// Its message's type name, as the graph declares it.
        type_name: &'static str,
    },
    /// A struct's `type_name` attribute as read is not its iceoryx2 type name.
    #[error("{name}: type_name {parsed:?} as read, {wire:?} in iceoryx2")]
    TypeName {
        /// The struct.
        name: &'static str,
        /// As parsed.
        parsed: Option<&'static str>,
        /// As `ZeroCopySend::type_name()` returns it.
        wire: Option<&'static str>,
    },
}

/// A service with its message.
#[derive(Debug, Clone, Copy)]
pub struct Service {
    /// How the graph declares it.
    pub spec: &'static ServiceSpec,
    /// The struct of its message.
    pub message: &'static str,
}

/// The checked contract.
#[derive(Debug, Clone)]
pub struct Contract {
    /// Every struct, each after the structs its fields use.
    pub structs: Vec<StructDef>,
    /// Every wire enum.
    pub enums: Vec<EnumDef>,
    /// Every module-level constant.
    pub consts: Vec<ConstDef>,
    /// Every service of the graph, in graph order.
    pub services: Vec<Service>,
    /// The task catalog.
    pub tasks: &'static [TaskSpec],
}

impl Contract {
    /// Checks `parsed` against the compiler's layouts and the graph.
    pub fn new(parsed: Parsed) -> Result<Self, ContractError> {
        let structs = dependency_order(&parsed.structs)?;
        for s in &structs {
            check_layout(s, &structs)?;
            if s.type_name != s.wire_type_name {
                return Err(ContractError::TypeName {
                    name: s.name,
                    parsed: s.type_name,
                    wire: s.wire_type_name,
                });
            }
        }
        let services = ServiceId::ALL
            .iter()
            .map(|id| {
                let spec = id.spec();
                structs
                    .iter()
                    .find(|s| s.type_name == Some(spec.type_name))
                    .map(|s| Service {
                        spec,
                        message: s.name,
                    })
                    .ok_or(ContractError::NoMessage {
                        service: spec.name,
                        type_name: spec.type_name,
                    })
            })
            .collect::<Result<_, _>>()?;
        let mut enums = parsed.enums;
        for e in &mut enums {
            for v in &mut e.variants {
                v.text = v.text.or_else(|| known_text(e.name, v.name));
            }
        }
        Ok(Self {
            structs,
            enums,
            consts: parsed.consts,
            services,
            tasks: &CATALOG,
        })
    }
}

/// The kebab- or snake-case name of a variant of the enums that are no
/// `wire_enum!`: a task's catalog name, a stage's dataset name.
fn known_text(enumeration: &str, variant: &str) -> Option<&'static str> {
    match enumeration {
        "TaskId" => CATALOG
            .iter()
            .find(|t| format!("{:?}", t.id) == variant)
            .map(|t| t.name),
        "Stage" => Stage::ALL
            .iter()
            .find(|s| format!("{s:?}") == variant)
            .map(|s| s.name()),
        _ => None,
    }
}

/// `structs` with each after those its fields use (source order otherwise).
fn dependency_order(structs: &[StructDef]) -> Result<Vec<StructDef>, ContractError> {
    fn visit(
        s: &StructDef,
        all: &[StructDef],
        out: &mut Vec<StructDef>,
    ) -> Result<(), ContractError> {
        if out.iter().any(|o| o.name == s.name) {
            return Ok(());
        }
        for f in &s.fields {
            if let Some(name) = struct_of(&f.ty) {
                let dep =
                    all.iter()
                        .find(|d| d.name == name)
                        .ok_or(ContractError::UnknownStruct {
                            owner: s.name,
                            field: f.name,
                            name,
                        })?;
                visit(dep, all, out)?;
            }
        }
        out.push(s.clone());
        Ok(())
    }
    let mut out = Vec::with_capacity(structs.len());
    for s in structs {
        visit(s, structs, &mut out)?;
    }
    Ok(out)
}

/// The struct a field type is made of, if any.
pub fn struct_of(ty: &Ty) -> Option<&'static str> {
    match ty {
        Ty::Struct(name) => Some(name),
        Ty::Array(elem, _) => struct_of(elem),
        _ => None,
    }
}

/// Size and alignment of `ty` in C, the structs' from the compiler (each
/// is checked on its own).
fn c_size_align(ty: &Ty, structs: &[StructDef]) -> (usize, usize) {
    match ty {
        Ty::U32 | Ty::F32 => (4, 4),
        Ty::U64 => (8, 8),
        Ty::Struct(name) => structs
            .iter()
            .find(|s| s.name == *name)
            .map_or((0, 1), |s| (s.size, s.align)),
        Ty::Array(elem, n) => {
            let (size, align) = c_size_align(elem, structs);
            (size * n, align)
        }
    }
}

/// Lays the parsed fields out as a C compiler (and ctypes) does and
/// compares with the compiler's figures.
fn check_layout(s: &StructDef, structs: &[StructDef]) -> Result<(), ContractError> {
    let mismatch = |name: String, what, c, rust| ContractError::Layout {
        name,
        what,
        c,
        rust,
    };
    let mut offset = 0usize;
    let mut align = 1usize;
    for f in &s.fields {
        if f.ty.rust() != f.rust_type {
            return Err(ContractError::FieldType {
                owner: s.name,
                field: f.name,
                parsed: f.ty.rust(),
                rust: f.rust_type.clone(),
            });
        }
        let (size, a) = c_size_align(&f.ty, structs);
        offset = offset.next_multiple_of(a);
        if offset != f.offset {
            return Err(mismatch(
                format!("{}.{}", s.name, f.name),
                "offset",
                offset,
                f.offset,
            ));
        }
        offset += size;
        align = align.max(a);
    }
    let size = offset.next_multiple_of(align);
    if align != s.align {
        return Err(mismatch(s.name.to_owned(), "alignment", align, s.align));
    }
    if size != s.size {
        return Err(mismatch(s.name.to_owned(), "size", size, s.size));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{FieldDef, shared_types};

    fn field(name: &'static str, ty: Ty, offset: usize) -> FieldDef {
        FieldDef {
            name,
            docs: "",
            rust_type: ty.rust(),
            ty,
            offset,
        }
    }

    fn pair(fields: Vec<FieldDef>, size: usize, align: usize) -> StructDef {
        StructDef {
            name: "Pair",
            module: "test",
            docs: "",
            type_name: None,
            wire_type_name: None,
            size,
            align,
            fields,
            consts: Vec::new(),
        }
    }

    #[test]
    fn shared_types_passes_and_every_service_has_its_message() {
        let contract = Contract::new(shared_types()).expect("the contract holds");
        assert_eq!(contract.services.len(), ServiceId::ALL.len());
        let message = |name: &str| {
            contract
                .services
                .iter()
                .find(|s| s.spec.name == name)
                .map(|s| s.message)
        };
        assert_eq!(message("teleop/observation"), Some("Observation"));
        assert_eq!(message("teleop/device_input"), Some("DeviceSample"));
        assert_eq!(message("teleop/control"), Some("ControlUpdate"));
        // Nested structs come before their users.
        let pos = |n: &str| contract.structs.iter().position(|s| s.name == n);
        assert!(pos("StageStamps") < pos("Tick"));
        assert!(pos("RobotState") < pos("Observation"));
        assert!(pos("PoseWire") < pos("ScenePoses"));
    }

    #[test]
    fn padding_is_found_and_a_misread_field_is_caught() {
        // u32 then u64: 4 bytes of padding, size 16, alignment 8.
        let ok = pair(vec![field("a", Ty::U32, 0), field("b", Ty::U64, 8)], 16, 8);
        assert_eq!(check_layout(&ok, &[]), Ok(()));
        // A parser that read `b` as u32 would put it at 4.
        let misread = pair(vec![field("a", Ty::U32, 0), field("b", Ty::U32, 8)], 16, 8);
        assert_eq!(
            check_layout(&misread, &[]),
            Err(ContractError::Layout {
                name: "Pair.b".to_owned(),
                what: "offset",
                c: 4,
                rust: 8
            })
        );
        // A u32 read as f32 lays out the same: the compiler's name tells.
        let mut wrong_kind = ok.clone();
        wrong_kind.fields[0].ty = Ty::F32;
        assert!(matches!(
            check_layout(&wrong_kind, &[]),
            Err(ContractError::FieldType { field: "a", .. })
        ));
        let short = pair(vec![field("a", Ty::Array(Box::new(Ty::F32), 3), 0)], 16, 4);
        assert!(matches!(
            check_layout(&short, &[]),
            Err(ContractError::Layout {
                what: "size",
                c: 12,
                rust: 16,
                ..
            })
        ));
    }

    #[test]
    fn a_service_without_its_struct_and_an_unknown_field_type_are_refused() {
        let mut parsed = shared_types();
        parsed.structs.retain(|s| s.name != "RunControl");
        assert_eq!(
            Contract::new(parsed).err(),
            Some(ContractError::NoMessage {
                service: "teleop/run_control",
                type_name: "teleop.RunControl.v1"
            })
        );
        let mut parsed = shared_types();
        parsed.structs.retain(|s| s.name != "StageStamps");
        assert!(matches!(
            Contract::new(parsed),
            Err(ContractError::UnknownStruct {
                name: "StageStamps",
                ..
            })
        ));
    }
}
