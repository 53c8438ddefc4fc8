//! What the build script reads from a shared-types source file: its
//! `#[repr(C)]` structs (fields, docs, iceoryx2 type name, associated
//! integer constants), its wire enums (`wire_enum!` invocations and
//! `#[repr(u32)]` enums) and its public integer and string constants.

use quote::ToTokens as _;
use syn::parse::{Parse, ParseStream};
use syn::{Attribute, Expr, Ident, Item, Lit, LitInt, LitStr, Meta, Token, Type, Visibility};

/// A field's type, as the mirrors can express it.
#[derive(Debug, Clone)]
pub enum FieldType {
    /// `u32`, `u64` or `f32`.
    Primitive(String),
    /// Another struct of shared-types, by name.
    Struct(String),
    /// `[T; N]`, with `N` as written (a literal or a constant's path).
    Array(Box<FieldType>, String),
}

/// One field of a struct.
#[derive(Debug, Clone)]
pub struct Field {
    pub name: String,
    pub docs: String,
    pub ty: FieldType,
}

/// A `#[repr(C)]` struct.
#[derive(Debug, Clone)]
pub struct Struct {
    pub name: String,
    pub docs: String,
    /// Its `type_name("...")` attribute, when it is a message of a service.
    pub type_name: Option<String>,
    pub fields: Vec<Field>,
    /// `pub const` integers of its inherent impls.
    pub consts: Vec<Const>,
}

/// One variant of a wire enum.
#[derive(Debug, Clone)]
pub struct Variant {
    pub name: String,
    pub docs: String,
    /// Its kebab-case name (`wire_enum!` only).
    pub text: Option<String>,
}

/// A `#[repr(u32)]` enum.
#[derive(Debug, Clone)]
pub struct Enum {
    pub name: String,
    pub docs: String,
    pub variants: Vec<Variant>,
}

/// A `pub const` of an integer or string type.
#[derive(Debug, Clone)]
pub struct Const {
    pub name: String,
    pub docs: String,
    /// True for `&str`.
    pub is_str: bool,
}

/// Everything read from one file.
#[derive(Debug, Default)]
pub struct Module {
    pub structs: Vec<Struct>,
    pub enums: Vec<Enum>,
    pub consts: Vec<Const>,
}

/// The items of `source` (the file `file`, for messages).
pub fn module(file: &str, source: &str) -> Result<Module, String> {
    let parsed = syn::parse_file(source).map_err(|e| format!("{file}: {e}"))?;
    let mut out = Module::default();
    let mut impls = Vec::new();
    for item in &parsed.items {
        match item {
            Item::Struct(s) if is_pub(&s.vis) && has_repr(&s.attrs, "C") => {
                out.structs.push(structure(file, s)?);
            }
            Item::Enum(e) if is_pub(&e.vis) && has_repr(&e.attrs, "u32") => out.enums.push(Enum {
                name: e.ident.to_string(),
                docs: docs(&e.attrs),
                variants: e
                    .variants
                    .iter()
                    .map(|v| Variant {
                        name: v.ident.to_string(),
                        docs: docs(&v.attrs),
                        text: None,
                    })
                    .collect(),
            }),
            Item::Macro(m) if m.mac.path.is_ident("wire_enum") => {
                let parsed: WireEnum = syn::parse2(m.mac.tokens.clone())
                    .map_err(|e| format!("{file}: a wire_enum! invocation: {e}"))?;
                out.enums.push(parsed.0);
            }
            Item::Const(c) if is_pub(&c.vis) => {
                if let Some(is_str) = const_kind(&c.ty) {
                    out.consts.push(Const {
                        name: c.ident.to_string(),
                        docs: docs(&c.attrs),
                        is_str,
                    });
                }
            }
            Item::Impl(i) if i.trait_.is_none() => impls.push(i),
            _ => {}
        }
    }
    // Associated constants of the structs (flag bits such as
    // `Observation::HELD_BEFORE`).
    for i in impls {
        let Type::Path(p) = &*i.self_ty else { continue };
        let Some(owner) = out
            .structs
            .iter_mut()
            .find(|s| p.path.is_ident(s.name.as_str()))
        else {
            continue;
        };
        for item in &i.items {
            if let syn::ImplItem::Const(c) = item
                && is_pub(&c.vis)
                && const_kind(&c.ty) == Some(false)
            {
                owner.consts.push(Const {
                    name: c.ident.to_string(),
                    docs: docs(&c.attrs),
                    is_str: false,
                });
            }
        }
    }
    Ok(out)
}

fn structure(file: &str, s: &syn::ItemStruct) -> Result<Struct, String> {
    let name = s.ident.to_string();
    let syn::Fields::Named(named) = &s.fields else {
        return Err(format!("{file}: {name} has no named fields"));
    };
    let fields = named
        .named
        .iter()
        .map(|f| {
            let field = f.ident.as_ref().map(Ident::to_string).unwrap_or_default();
            Ok(Field {
                ty: field_type(&f.ty).ok_or_else(|| {
                    format!(
                        "{file}: {name}.{field} has type `{}`, which the Python mirrors cannot \
                         express (teach tools/py-mirrors/build/parse.rs)",
                        f.ty.to_token_stream()
                    )
                })?,
                name: field,
                docs: docs(&f.attrs),
            })
        })
        .collect::<Result<_, String>>()?;
    Ok(Struct {
        docs: docs(&s.attrs),
        type_name: type_name(&s.attrs),
        name,
        fields,
        consts: Vec::new(),
    })
}

fn field_type(ty: &Type) -> Option<FieldType> {
    match ty {
        Type::Path(p) if p.qself.is_none() => {
            let ident = p.path.get_ident()?.to_string();
            Some(match ident.as_str() {
                "u32" | "u64" | "f32" => FieldType::Primitive(ident),
                _ => FieldType::Struct(ident),
            })
        }
        Type::Array(a) => Some(FieldType::Array(
            Box::new(field_type(&a.elem)?),
            a.len.to_token_stream().to_string(),
        )),
        _ => None,
    }
}

/// Some(false) for an integer constant, Some(true) for a string one.
fn const_kind(ty: &Type) -> Option<bool> {
    match ty {
        Type::Path(p) => {
            let ident = p.path.get_ident()?.to_string();
            matches!(ident.as_str(), "usize" | "u32" | "u64").then_some(false)
        }
        Type::Reference(r) => match &*r.elem {
            Type::Path(p) if p.path.is_ident("str") => Some(true),
            _ => None,
        },
        _ => None,
    }
}

fn is_pub(vis: &Visibility) -> bool {
    matches!(vis, Visibility::Public(_))
}

fn has_repr(attrs: &[Attribute], repr: &str) -> bool {
    attrs
        .iter()
        .any(|a| a.path().is_ident("repr") && a.parse_args::<Ident>().is_ok_and(|i| i == repr))
}

/// The `type_name("...")` of `#[cfg_attr(feature = "ipc", type_name("..."))]`.
fn type_name(attrs: &[Attribute]) -> Option<String> {
    attrs
        .iter()
        .filter(|a| a.path().is_ident("cfg_attr"))
        .filter_map(|a| {
            a.parse_args_with(syn::punctuated::Punctuated::<Meta, Token![,]>::parse_terminated)
                .ok()
        })
        .flat_map(|metas| metas.into_iter())
        .find_map(|meta| match meta {
            Meta::List(list) if list.path.is_ident("type_name") => {
                list.parse_args::<LitStr>().ok().map(|s| s.value())
            }
            _ => None,
        })
}

/// The doc comment, one line per `///` line, the leading space dropped.
fn docs(attrs: &[Attribute]) -> String {
    attrs
        .iter()
        .filter_map(|a| match &a.meta {
            Meta::NameValue(nv) if nv.path.is_ident("doc") => match &nv.value {
                Expr::Lit(l) => match &l.lit {
                    Lit::Str(s) => Some(s.value()),
                    _ => None,
                },
                _ => None,
            },
            _ => None,
        })
        .map(|line| line.strip_prefix(' ').unwrap_or(&line).to_owned())
        .collect::<Vec<_>>()
        .join("\n")
}

/// A `wire_enum!` invocation: `Name { Variant = 0 => "text", ... }` with
/// doc comments on the enum and each variant.
struct WireEnum(Enum);

impl Parse for WireEnum {
    fn parse(input: ParseStream<'_>) -> syn::Result<Self> {
        let attrs = input.call(Attribute::parse_outer)?;
        let name: Ident = input.parse()?;
        let body;
        syn::braced!(body in input);
        let mut variants = Vec::new();
        while !body.is_empty() {
            let attrs = body.call(Attribute::parse_outer)?;
            let variant: Ident = body.parse()?;
            body.parse::<Token![=]>()?;
            body.parse::<LitInt>()?;
            body.parse::<Token![=>]>()?;
            let text: LitStr = body.parse()?;
            if !body.is_empty() {
                body.parse::<Token![,]>()?;
            }
            variants.push(Variant {
                name: variant.to_string(),
                docs: docs(&attrs),
                text: Some(text.value()),
            });
        }
        Ok(WireEnum(Enum {
            name: name.to_string(),
            docs: docs(&attrs),
            variants,
        }))
    }
}
