//! What the build script read from shared-types' source (`build/`), with
//! every size, offset and value taken from the compiler.

/// A field's type.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Ty {
    /// `u32`.
    U32,
    /// `u64`.
    U64,
    /// `f32`.
    F32,
    /// Another struct of shared-types, by name.
    Struct(&'static str),
    /// A fixed array of `.1` elements.
    Array(Box<Ty>, usize),
}

/// One field of a struct.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FieldDef {
    /// Its name.
    pub name: &'static str,
    /// Its doc comment.
    pub docs: &'static str,
    /// Its type.
    pub ty: Ty,
    /// Its offset, as `offset_of!` says.
    pub offset: usize,
    /// Its type as the compiler names it, module paths dropped
    /// (`[f32; 64]`, `StageStamps`).
    pub rust_type: String,
}

/// A `#[repr(C)]` struct.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StructDef {
    /// Its name.
    pub name: &'static str,
    /// The shared-types module it is declared in.
    pub module: &'static str,
    /// Its doc comment.
    pub docs: &'static str,
    /// Its `type_name("...")` attribute, for the messages of services.
    pub type_name: Option<&'static str>,
    /// Its `ZeroCopySend::type_name()`, for the same structs.
    pub wire_type_name: Option<&'static str>,
    /// `size_of`.
    pub size: usize,
    /// `align_of`.
    pub align: usize,
    /// Its fields in declaration order.
    pub fields: Vec<FieldDef>,
    /// Its associated integer constants (flag bits).
    pub consts: Vec<ConstDef>,
}

/// One variant of a `#[repr(u32)]` enum.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct VariantDef {
    /// Its name.
    pub name: &'static str,
    /// Its doc comment.
    pub docs: &'static str,
    /// Its discriminant.
    pub value: u64,
    /// Its kebab-case name, for the `wire_enum!` enums.
    pub text: Option<&'static str>,
}

/// A `#[repr(u32)]` enum.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct EnumDef {
    /// Its name.
    pub name: &'static str,
    /// The shared-types module it is declared in.
    pub module: &'static str,
    /// Its doc comment.
    pub docs: &'static str,
    /// Its variants in declaration order.
    pub variants: Vec<VariantDef>,
}

/// The value of a constant.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ConstValue {
    /// An integer.
    Int(u64),
    /// A string.
    Str(&'static str),
}

/// A public constant.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ConstDef {
    /// Its name.
    pub name: &'static str,
    /// The shared-types module it is declared in.
    pub module: &'static str,
    /// Its doc comment.
    pub docs: &'static str,
    /// Its value.
    pub value: ConstValue,
}

/// Everything the build script read, in source order (files sorted by
/// name).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Parsed {
    /// The `#[repr(C)]` structs.
    pub structs: Vec<StructDef>,
    /// The `#[repr(u32)]` enums.
    pub enums: Vec<EnumDef>,
    /// The module-level integer and string constants.
    pub consts: Vec<ConstDef>,
}

/// The compiler's name of the type of the field `field` reads, module
/// paths dropped: what the parser's [`Ty`] must render to.
fn rust_type<T, F>(_field: fn(&T) -> &F) -> String {
    strip_paths(core::any::type_name::<F>())
}

/// `[shared_types::scene::SceneShape; 96]` -> `[SceneShape; 96]`.
pub fn strip_paths(name: &str) -> String {
    let mut out = String::with_capacity(name.len());
    let mut segment = String::new();
    let mut chars = name.chars().peekable();
    while let Some(c) = chars.next() {
        if c == ':' && chars.peek() == Some(&':') {
            chars.next();
            segment.clear();
        } else if c.is_alphanumeric() || c == '_' {
            segment.push(c);
        } else {
            out.push_str(&segment);
            segment.clear();
            out.push(c);
        }
    }
    out.push_str(&segment);
    out
}

impl Ty {
    /// The type as Rust writes it (`[f32; 64]`), to compare with the
    /// compiler's [`FieldDef::rust_type`].
    pub fn rust(&self) -> String {
        match self {
            Ty::U32 => "u32".to_owned(),
            Ty::U64 => "u64".to_owned(),
            Ty::F32 => "f32".to_owned(),
            Ty::Struct(name) => (*name).to_owned(),
            Ty::Array(elem, n) => format!("[{}; {n}]", elem.rust()),
        }
    }
}

include!(concat!(env!("OUT_DIR"), "/model.rs"));

/// What the build script read from shared-types.
pub fn shared_types() -> Parsed {
    parsed()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_compilers_names_lose_their_paths_and_match_the_parsed_types() {
        assert_eq!(
            strip_paths("[shared_types::scene::SceneShape; 96]"),
            "[SceneShape; 96]"
        );
        assert_eq!(strip_paths("u64"), "u64");
        let nested = Ty::Array(Box::new(Ty::Array(Box::new(Ty::F32), 3)), 2);
        assert_eq!(nested.rust(), "[[f32; 3]; 2]");
        assert_eq!(rust_type(|s: &shared_types::Tick| &s.stamps), "StageStamps");
        assert_eq!(
            rust_type(|s: &shared_types::Observation| &s.values),
            "[f32; 64]"
        );
    }
}
