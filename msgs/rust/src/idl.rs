//! A parser for ROS 2 `.msg` and `.srv` definitions (the rosidl interface language),
//! enough to check the Rust types against them and to resolve their dependencies.

use std::fmt;

/// A parsed message definition (for a service: its request or its response).
#[derive(Debug, Clone, PartialEq)]
pub struct MessageDefinition {
    pub package: String,
    pub name: String,
    pub constants: Vec<Constant>,
    pub fields: Vec<Field>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Field {
    pub name: String,
    pub ty: FieldType,
    /// The default value as written, if any.
    pub default: Option<String>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Constant {
    pub name: String,
    pub ty: FieldType,
    pub value: String,
}

#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FieldType {
    pub base: BaseType,
    pub array: ArraySize,
}

#[derive(Debug, Clone, PartialEq, Eq)]
pub enum BaseType {
    Primitive(Primitive),
    /// `string` or `string<=N`.
    String {
        bound: Option<usize>,
    },
    /// `wstring` or `wstring<=N`.
    WString {
        bound: Option<usize>,
    },
    /// A message type, with its package resolved.
    Message {
        package: String,
        name: String,
    },
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Primitive {
    Bool,
    Byte,
    Char,
    Int8,
    Uint8,
    Int16,
    Uint16,
    Int32,
    Uint32,
    Int64,
    Uint64,
    Float32,
    Float64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ArraySize {
    Single,
    /// `T[]`
    Unbounded,
    /// `T[<=N]`
    Bounded(usize),
    /// `T[N]`
    Fixed(usize),
}

#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{interface}, line {line}: {reason}: `{text}`")]
pub struct ParseError {
    pub interface: String,
    pub line: usize,
    pub text: String,
    pub reason: String,
}

impl Primitive {
    fn from_name(name: &str) -> Option<Self> {
        Some(match name {
            "bool" => Primitive::Bool,
            "byte" => Primitive::Byte,
            "char" => Primitive::Char,
            "int8" => Primitive::Int8,
            "uint8" => Primitive::Uint8,
            "int16" => Primitive::Int16,
            "uint16" => Primitive::Uint16,
            "int32" => Primitive::Int32,
            "uint32" => Primitive::Uint32,
            "int64" => Primitive::Int64,
            "uint64" => Primitive::Uint64,
            "float32" => Primitive::Float32,
            "float64" => Primitive::Float64,
            _ => return None,
        })
    }
}

impl fmt::Display for FieldType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.base {
            BaseType::Primitive(p) => write!(f, "{}", format!("{p:?}").to_lowercase())?,
            BaseType::String { bound: None } => f.write_str("string")?,
            BaseType::String { bound: Some(n) } => write!(f, "string<={n}")?,
            BaseType::WString { bound: None } => f.write_str("wstring")?,
            BaseType::WString { bound: Some(n) } => write!(f, "wstring<={n}")?,
            BaseType::Message { package, name } => write!(f, "{package}/{name}")?,
        }
        match self.array {
            ArraySize::Single => Ok(()),
            ArraySize::Unbounded => f.write_str("[]"),
            ArraySize::Bounded(n) => write!(f, "[<={n}]"),
            ArraySize::Fixed(n) => write!(f, "[{n}]"),
        }
    }
}

impl FieldType {
    /// The message type this field refers to, as `package/Name`, if it is not a builtin.
    pub fn message_dependency(&self) -> Option<String> {
        match &self.base {
            BaseType::Message { package, name } => Some(format!("{package}/{name}")),
            _ => None,
        }
    }
}

impl MessageDefinition {
    /// The message types this definition refers to, as `package/Name`, in order of first use.
    pub fn dependencies(&self) -> Vec<String> {
        let mut deps: Vec<String> = Vec::new();
        for field in &self.fields {
            if let Some(dep) = field.ty.message_dependency() {
                if !deps.contains(&dep) {
                    deps.push(dep);
                }
            }
        }
        deps
    }
}

/// Parses a `.msg` file's text. `package` resolves unqualified type names.
pub fn parse_message(package: &str, name: &str, text: &str) -> Result<MessageDefinition, ParseError> {
    parse_lines(package, name, text.lines().enumerate().map(|(i, l)| (i + 1, l)))
}

/// Parses a `.srv` file's text into its request and response (`Name_Request`, `Name_Response`).
pub fn parse_service(
    package: &str,
    name: &str,
    text: &str,
) -> Result<(MessageDefinition, MessageDefinition), ParseError> {
    let lines: Vec<(usize, &str)> = text.lines().enumerate().map(|(i, l)| (i + 1, l)).collect();
    let separators: Vec<usize> =
        lines.iter().enumerate().filter(|(_, (_, l))| l.trim() == "---").map(|(i, _)| i).collect();
    let [split] = separators[..] else {
        return Err(ParseError {
            interface: format!("{package}/srv/{name}"),
            line: lines.len(),
            text: String::new(),
            reason: format!("a service needs exactly one `---` separator, found {}", separators.len()),
        });
    };
    let request = parse_lines(package, &format!("{name}_Request"), lines[..split].iter().copied())?;
    let response = parse_lines(package, &format!("{name}_Response"), lines[split + 1..].iter().copied())?;
    Ok((request, response))
}

fn parse_lines<'a>(
    package: &str,
    name: &str,
    lines: impl Iterator<Item = (usize, &'a str)>,
) -> Result<MessageDefinition, ParseError> {
    let mut definition = MessageDefinition {
        package: package.to_owned(),
        name: name.to_owned(),
        constants: Vec::new(),
        fields: Vec::new(),
    };
    for (line_number, raw) in lines {
        let error = |reason: String| ParseError {
            interface: format!("{package}/{name}"),
            line: line_number,
            text: raw.trim().to_owned(),
            reason,
        };
        let line = raw.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let (type_token, rest) =
            line.split_once(char::is_whitespace).ok_or_else(|| error("expected `<type> <name>`".into()))?;
        let ty = parse_type(package, type_token).map_err(error)?;
        let is_string = matches!(ty.base, BaseType::String { .. } | BaseType::WString { .. });
        let rest = rest.trim();
        let name_end = rest.find(|c: char| c.is_whitespace() || c == '=' || c == '#').unwrap_or(rest.len());
        let (member, after) = rest.split_at(name_end);
        let after = after.trim_start();
        if let Some(value) = after.strip_prefix('=') {
            // String constants run to the end of the line, `#` included.
            let value = if is_string { value.trim() } else { strip_comment(value) };
            check_constant_name(member).map_err(error)?;
            definition.constants.push(Constant { name: member.to_owned(), ty, value: value.to_owned() });
        } else {
            check_field_name(member).map_err(error)?;
            let default = strip_comment(after);
            let default = (!default.is_empty()).then(|| default.to_owned());
            if definition.fields.iter().any(|f| f.name == member) {
                return Err(error(format!("field `{member}` is declared twice")));
            }
            definition.fields.push(Field { name: member.to_owned(), ty, default });
        }
    }
    Ok(definition)
}

fn strip_comment(text: &str) -> &str {
    text.split('#').next().unwrap_or("").trim()
}

fn parse_type(package: &str, token: &str) -> Result<FieldType, String> {
    let (base, array) = match token.find('[') {
        None => (token, ArraySize::Single),
        Some(open) => {
            let inner =
                token[open + 1..].strip_suffix(']').ok_or_else(|| format!("unclosed array bracket in `{token}`"))?;
            let size = |digits: &str| digits.parse::<usize>().map_err(|_| format!("bad array size in `{token}`"));
            let array = if inner.is_empty() {
                ArraySize::Unbounded
            } else if let Some(bound) = inner.strip_prefix("<=") {
                ArraySize::Bounded(size(bound)?)
            } else {
                ArraySize::Fixed(size(inner)?)
            };
            (&token[..open], array)
        }
    };
    let bounded = |prefix: &str| -> Result<Option<Option<usize>>, String> {
        match base.strip_prefix(prefix) {
            None => Ok(None),
            Some("") => Ok(Some(None)),
            Some(bound) => match bound.strip_prefix("<=").and_then(|n| n.parse().ok()) {
                Some(n) => Ok(Some(Some(n))),
                None => Err(format!("bad string bound in `{token}`")),
            },
        }
    };
    let base = if let Some(primitive) = Primitive::from_name(base) {
        BaseType::Primitive(primitive)
    } else if let Some(bound) = bounded("wstring")? {
        BaseType::WString { bound }
    } else if let Some(bound) = bounded("string")? {
        BaseType::String { bound }
    } else {
        resolve_message_type(package, base)?
    };
    Ok(FieldType { base, array })
}

fn resolve_message_type(package: &str, name: &str) -> Result<BaseType, String> {
    let parts: Vec<&str> = name.split('/').collect();
    let (package, name) = match parts[..] {
        ["Header"] => ("std_msgs", "Header"),
        [name] => (package, name),
        [package, name] | [package, "msg", name] => (package, name),
        _ => return Err(format!("`{name}` is not a type name")),
    };
    let valid =
        name.chars().next().is_some_and(|c| c.is_ascii_uppercase()) && name.chars().all(|c| c.is_ascii_alphanumeric());
    if !valid {
        return Err(format!("unknown type `{name}` (not a builtin, and not a CamelCase message name)"));
    }
    Ok(BaseType::Message { package: package.to_owned(), name: name.to_owned() })
}

/// Words the generated C and C++ code cannot use as member names (rosidl copies names verbatim).
const C_AND_CPP_KEYWORDS: &[&str] = &[
    "alignas",
    "alignof",
    "and",
    "and_eq",
    "asm",
    "auto",
    "bitand",
    "bitor",
    "bool",
    "break",
    "case",
    "catch",
    "char",
    "class",
    "compl",
    "const",
    "constexpr",
    "const_cast",
    "continue",
    "decltype",
    "default",
    "delete",
    "do",
    "double",
    "dynamic_cast",
    "else",
    "enum",
    "explicit",
    "export",
    "extern",
    "false",
    "float",
    "for",
    "friend",
    "goto",
    "if",
    "inline",
    "int",
    "long",
    "mutable",
    "namespace",
    "new",
    "noexcept",
    "not",
    "not_eq",
    "nullptr",
    "operator",
    "or",
    "or_eq",
    "private",
    "protected",
    "public",
    "register",
    "reinterpret_cast",
    "restrict",
    "return",
    "short",
    "signed",
    "sizeof",
    "static",
    "static_assert",
    "static_cast",
    "struct",
    "switch",
    "template",
    "this",
    "thread_local",
    "throw",
    "true",
    "try",
    "typedef",
    "typeid",
    "typename",
    "union",
    "unsigned",
    "using",
    "virtual",
    "void",
    "volatile",
    "wchar_t",
    "while",
    "xor",
    "xor_eq",
];

fn check_field_name(name: &str) -> Result<(), String> {
    let well_formed = name.chars().next().is_some_and(|c| c.is_ascii_lowercase())
        && name.chars().all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_')
        && !name.contains("__")
        && !name.ends_with('_');
    if !well_formed {
        return Err(format!(
            "field name `{name}` must be lower_snake_case: a letter first, no double or trailing underscore"
        ));
    }
    if C_AND_CPP_KEYWORDS.contains(&name) {
        return Err(format!("field name `{name}` is a C/C++ keyword, so the generated code would not compile"));
    }
    Ok(())
}

fn check_constant_name(name: &str) -> Result<(), String> {
    let well_formed = name.chars().next().is_some_and(|c| c.is_ascii_uppercase())
        && name.chars().all(|c| c.is_ascii_uppercase() || c.is_ascii_digit() || c == '_');
    if well_formed {
        Ok(())
    } else {
        Err(format!("constant name `{name}` must be UPPER_SNAKE_CASE"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_fields_arrays_constants_defaults_and_comments() {
        let text = "# leading comment\n\
                    uint8 START=0   # a constant\n\
                    string GREETING=hello # kept\n\
                    std_msgs/Header header\n\
                    Header other\n\
                    float64[] values  # trailing comment\n\
                    int32[3] fixed\n\
                    string<=8[<=4] names\n\
                    DemoWeight[] demos\n\
                    uint32 count 7\n";
        let def = parse_message("wgail_msgs", "Example", text).unwrap();
        assert_eq!(def.constants.len(), 2);
        assert_eq!(def.constants[0].value, "0");
        assert_eq!(def.constants[1].value, "hello # kept");
        let types: Vec<String> = def.fields.iter().map(|f| format!("{} {}", f.ty, f.name)).collect();
        assert_eq!(
            types,
            [
                "std_msgs/Header header",
                "std_msgs/Header other",
                "float64[] values",
                "int32[3] fixed",
                "string<=8[<=4] names",
                "wgail_msgs/DemoWeight[] demos",
                "uint32 count",
            ]
        );
        assert_eq!(def.fields[6].default.as_deref(), Some("7"));
        assert_eq!(def.dependencies(), ["std_msgs/Header", "wgail_msgs/DemoWeight"]);
    }

    #[test]
    fn splits_services_and_rejects_a_missing_separator() {
        let (request, response) = parse_service("std_srvs", "Trigger", "---\nbool success\nstring message\n").unwrap();
        assert!(request.fields.is_empty());
        assert_eq!(request.name, "Trigger_Request");
        assert_eq!(response.fields.len(), 2);
        let err = parse_service("p", "S", "bool a\n").unwrap_err();
        assert!(err.reason.contains("exactly one `---`"), "{err}");
    }

    #[test]
    fn rejects_a_cpp_keyword_as_a_field_name() {
        let err = parse_message("wgail_msgs", "Bad", "string demo_id\nstring operator\n").unwrap_err();
        assert_eq!(err.line, 2);
        assert!(err.to_string().contains("`operator` is a C/C++ keyword"), "{err}");
    }

    #[test]
    fn errors_name_the_interface_line_and_problem() {
        let err = parse_message("wgail_msgs", "Bad", "uint32 ok\nfloat64[x] values\n").unwrap_err();
        assert_eq!(err.to_string(), "wgail_msgs/Bad, line 2: bad array size in `float64[x]`: `float64[x] values`");
        let err = parse_message("wgail_msgs", "Bad", "flaot64 x\n").unwrap_err();
        assert!(err.reason.contains("unknown type `flaot64`"), "{err}");
        let err = parse_message("wgail_msgs", "Bad", "uint32 x\nuint32 x\n").unwrap_err();
        assert!(err.reason.contains("declared twice"), "{err}");
    }
}
