//! Tokenizer and recursive-descent parser for the LCM type language.

use crate::ast::{Constant, Dim, Member, Primitive, StructDef, TypeRef};

/// A syntax error, with the file, line and column where it was found.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{file}:{line}:{column}: {message}")]
pub struct ParseError {
    pub file: String,
    pub line: usize,
    pub column: usize,
    pub message: String,
}

#[derive(Debug, Clone, PartialEq)]
enum Tok {
    Word(String),
    Punct(char),
}

#[derive(Debug, Clone)]
struct Token {
    tok: Tok,
    line: usize,
    column: usize,
    /// Comment text that immediately precedes this token.
    comment: Option<String>,
}

fn is_word_char(c: char) -> bool {
    // Words cover identifiers, dotted names and numeric literals (1e-3, 0x1F, -5).
    c.is_ascii_alphanumeric() || matches!(c, '_' | '.' | '-' | '+')
}

fn tokenize(src: &str, file: &str) -> Result<Vec<Token>, ParseError> {
    let chars: Vec<char> = src.chars().collect();
    let mut out = Vec::new();
    let (mut i, mut line, mut column) = (0usize, 1usize, 1usize);
    let mut pending: Vec<String> = Vec::new();
    let advance = |i: &mut usize, line: &mut usize, column: &mut usize, c: char| {
        *i += 1;
        if c == '\n' {
            *line += 1;
            *column = 1;
        } else {
            *column += 1;
        }
    };
    while i < chars.len() {
        let c = chars[i];
        if c.is_whitespace() {
            // A blank line separates a comment from what follows.
            if c == '\n' && chars.get(i + 1) == Some(&'\n') {
                pending.clear();
            }
            advance(&mut i, &mut line, &mut column, c);
            continue;
        }
        if c == '/' && chars.get(i + 1) == Some(&'/') {
            let start = i + 2;
            while i < chars.len() && chars[i] != '\n' {
                let c = chars[i];
                advance(&mut i, &mut line, &mut column, c);
            }
            pending.push(
                chars[start..i]
                    .iter()
                    .collect::<String>()
                    .trim()
                    .to_string(),
            );
            continue;
        }
        if c == '/' && chars.get(i + 1) == Some(&'*') {
            let (l0, c0) = (line, column);
            advance(&mut i, &mut line, &mut column, '/');
            advance(&mut i, &mut line, &mut column, '*');
            let start = i;
            loop {
                if i + 1 >= chars.len() {
                    return Err(ParseError {
                        file: file.into(),
                        line: l0,
                        column: c0,
                        message: "unterminated /* comment".into(),
                    });
                }
                if chars[i] == '*' && chars[i + 1] == '/' {
                    break;
                }
                let c = chars[i];
                advance(&mut i, &mut line, &mut column, c);
            }
            let text: String = chars[start..i].iter().collect();
            for l in text.lines() {
                pending.push(l.trim().trim_start_matches('*').trim().to_string());
            }
            advance(&mut i, &mut line, &mut column, '*');
            advance(&mut i, &mut line, &mut column, '/');
            continue;
        }
        let comment = if pending.is_empty() {
            None
        } else {
            let text = pending.join("\n").trim().to_string();
            pending.clear();
            (!text.is_empty()).then_some(text)
        };
        let (tl, tc) = (line, column);
        if matches!(c, '{' | '}' | '[' | ']' | ';' | ',' | '=') {
            advance(&mut i, &mut line, &mut column, c);
            out.push(Token {
                tok: Tok::Punct(c),
                line: tl,
                column: tc,
                comment,
            });
        } else if is_word_char(c) {
            let start = i;
            while i < chars.len() && is_word_char(chars[i]) {
                let c = chars[i];
                advance(&mut i, &mut line, &mut column, c);
            }
            out.push(Token {
                tok: Tok::Word(chars[start..i].iter().collect()),
                line: tl,
                column: tc,
                comment,
            });
        } else {
            return Err(ParseError {
                file: file.into(),
                line,
                column,
                message: format!("unexpected character {c:?}"),
            });
        }
    }
    Ok(out)
}

struct Parser<'a> {
    toks: Vec<Token>,
    pos: usize,
    file: &'a str,
}

fn is_identifier(s: &str) -> bool {
    let mut chars = s.chars();
    matches!(chars.next(), Some(c) if c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
}

fn is_type_name(s: &str) -> bool {
    !s.is_empty() && s.split('.').all(is_identifier)
}

impl<'a> Parser<'a> {
    fn error_at(&self, tok: Option<&Token>, message: String) -> ParseError {
        let (line, column) = match tok.or_else(|| self.toks.last()) {
            Some(t) => (t.line, t.column),
            None => (1, 1),
        };
        ParseError {
            file: self.file.into(),
            line,
            column,
            message,
        }
    }

    fn peek(&self) -> Option<&Token> {
        self.toks.get(self.pos)
    }

    fn next(&mut self, what: &str) -> Result<Token, ParseError> {
        match self.toks.get(self.pos) {
            Some(t) => {
                self.pos += 1;
                Ok(t.clone())
            }
            None => Err(self.error_at(None, format!("expected {what}, found end of file"))),
        }
    }

    fn word(&mut self, what: &str) -> Result<(String, Token), ParseError> {
        let t = self.next(what)?;
        match &t.tok {
            Tok::Word(w) => Ok((w.clone(), t)),
            Tok::Punct(p) => Err(self.error_at(Some(&t), format!("expected {what}, found '{p}'"))),
        }
    }

    fn identifier(&mut self, what: &str) -> Result<String, ParseError> {
        let (w, t) = self.word(what)?;
        if !is_identifier(&w) {
            return Err(self.error_at(Some(&t), format!("expected {what}, found '{w}'")));
        }
        Ok(w)
    }

    fn punct(&mut self, p: char) -> Result<(), ParseError> {
        let t = self.next(&format!("'{p}'"))?;
        match &t.tok {
            Tok::Punct(q) if *q == p => Ok(()),
            Tok::Punct(q) => Err(self.error_at(Some(&t), format!("expected '{p}', found '{q}'"))),
            Tok::Word(w) => Err(self.error_at(Some(&t), format!("expected '{p}', found '{w}'"))),
        }
    }

    fn eat_punct(&mut self, p: char) -> bool {
        if matches!(self.peek(), Some(Token { tok: Tok::Punct(q), .. }) if *q == p) {
            self.pos += 1;
            true
        } else {
            false
        }
    }

    fn file(&mut self) -> Result<Vec<StructDef>, ParseError> {
        let mut package = String::new();
        let mut structs = Vec::new();
        while self.peek().is_some() {
            let (w, t) = self.word("'package' or 'struct'")?;
            match w.as_str() {
                "package" => {
                    if !structs.is_empty() || !package.is_empty() {
                        return Err(self.error_at(
                            Some(&t),
                            "'package' must come once, before any struct".into(),
                        ));
                    }
                    let (name, nt) = self.word("a package name")?;
                    if !is_type_name(&name) {
                        return Err(self.error_at(Some(&nt), format!("invalid package name '{name}'")));
                    }
                    package = name;
                    self.punct(';')?;
                }
                "struct" => structs.push(self.struct_def(&package, t.comment.clone())?),
                "enum" => {
                    return Err(self.error_at(
                        Some(&t),
                        "enums are not supported (deprecated in LCM): use an integer member with constants".into(),
                    ))
                }
                other => {
                    return Err(self.error_at(
                        Some(&t),
                        format!("expected 'package' or 'struct', found '{other}'"),
                    ))
                }
            }
        }
        Ok(structs)
    }

    fn struct_def(
        &mut self,
        package: &str,
        comment: Option<String>,
    ) -> Result<StructDef, ParseError> {
        let name_tok = self.peek().cloned();
        let name = self.identifier("a struct name")?;
        let source = match &name_tok {
            Some(t) => format!("{}:{}", self.file, t.line),
            None => self.file.to_string(),
        };
        self.punct('{')?;
        let mut def = StructDef {
            package: package.to_string(),
            name,
            members: Vec::new(),
            constants: Vec::new(),
            comment,
            source,
        };
        loop {
            if self.eat_punct('}') {
                break;
            }
            let (w, t) = self.word("a member type, 'const' or '}'")?;
            if w == "const" {
                self.constants(&mut def, t.comment.clone())?;
            } else {
                self.members(&mut def, w, &t)?;
            }
        }
        Ok(def)
    }

    fn constants(
        &mut self,
        def: &mut StructDef,
        comment: Option<String>,
    ) -> Result<(), ParseError> {
        let (tyname, tt) = self.word("a constant's type")?;
        let ty = match Primitive::from_name(&tyname) {
            Some(p) if p.is_integer() || matches!(p, Primitive::Float | Primitive::Double) => p,
            _ => {
                return Err(self.error_at(
                    Some(&tt),
                    format!(
                        "constants must be of an integer, float or double type, not '{tyname}'"
                    ),
                ))
            }
        };
        loop {
            let name = self.identifier("a constant name")?;
            self.punct('=')?;
            let (value, vt) = self.word("a constant value")?;
            check_constant(ty, &value)
                .map_err(|m| self.error_at(Some(&vt), format!("constant {name}: {m}")))?;
            def.constants.push(Constant {
                ty,
                name,
                value,
                comment: comment.clone(),
            });
            if !self.eat_punct(',') {
                break;
            }
        }
        self.punct(';')
    }

    fn members(
        &mut self,
        def: &mut StructDef,
        tyname: String,
        tt: &Token,
    ) -> Result<(), ParseError> {
        if !is_type_name(&tyname) {
            return Err(self.error_at(Some(tt), format!("expected a type name, found '{tyname}'")));
        }
        let ty = match Primitive::from_name(&tyname) {
            Some(p) => TypeRef::Primitive(p),
            // An unqualified struct name refers to this file's package.
            None if !tyname.contains('.') && !def.package.is_empty() => {
                TypeRef::Struct(format!("{}.{tyname}", def.package))
            }
            None => TypeRef::Struct(tyname),
        };
        loop {
            let name_tok = self.peek().cloned();
            let name = self.identifier("a member name")?;
            let mut dims = Vec::new();
            while self.eat_punct('[') {
                let (size, st) = self.word("an array size")?;
                let dim = if size.chars().all(|c| c.is_ascii_digit()) {
                    let n: usize = size.parse().map_err(|_| {
                        self.error_at(Some(&st), format!("array size '{size}' is too large"))
                    })?;
                    Dim::Const {
                        size: n,
                        text: size,
                    }
                } else if is_identifier(&size) {
                    Dim::Var { length_field: size }
                } else {
                    return Err(self.error_at(
                        Some(&st),
                        format!(
                            "array size must be a decimal number or a member name, found '{size}'"
                        ),
                    ));
                };
                dims.push(dim);
                self.punct(']')?;
            }
            if def.members.iter().any(|m| m.name == name)
                || def.constants.iter().any(|c| c.name == name)
            {
                return Err(self.error_at(
                    name_tok.as_ref(),
                    format!("'{name}' is declared twice in {}", def.name),
                ));
            }
            def.members.push(Member {
                name,
                ty: ty.clone(),
                dims,
                comment: tt.comment.clone(),
            });
            if !self.eat_punct(',') {
                break;
            }
        }
        self.punct(';')
    }
}

fn parse_int(text: &str) -> Option<i128> {
    let (neg, body) = match text.strip_prefix('-') {
        Some(rest) => (true, rest),
        None => (false, text.strip_prefix('+').unwrap_or(text)),
    };
    let v = if let Some(hex) = body.strip_prefix("0x").or_else(|| body.strip_prefix("0X")) {
        i128::from_str_radix(hex, 16).ok()?
    } else {
        body.parse::<i128>().ok()?
    };
    Some(if neg { -v } else { v })
}

fn check_constant(ty: Primitive, value: &str) -> Result<(), String> {
    let range = match ty {
        Primitive::Int8 => i8::MIN as i128..=i8::MAX as i128,
        Primitive::Int16 => i16::MIN as i128..=i16::MAX as i128,
        Primitive::Int32 => i32::MIN as i128..=i32::MAX as i128,
        Primitive::Int64 => i64::MIN as i128..=i64::MAX as i128,
        _ => {
            return value
                .parse::<f64>()
                .map(|_| ())
                .map_err(|_| format!("'{value}' is not a number"))
        }
    };
    match parse_int(value) {
        Some(v) if range.contains(&v) => Ok(()),
        Some(_) => Err(format!("'{value}' does not fit in {}", ty.name())),
        None => Err(format!("'{value}' is not an integer")),
    }
}

/// Parse one `.lcm` file's text; `file` is used in error messages.
pub fn parse(src: &str, file: &str) -> Result<Vec<StructDef>, ParseError> {
    let toks = tokenize(src, file)?;
    Parser { toks, pos: 0, file }.file()
}

/// The integer value of a checked integer constant, for emitters.
pub(crate) fn integer_value(text: &str) -> i128 {
    parse_int(text).expect("constant values are checked when parsed")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_members_arrays_constants_and_comments() {
        let src = r#"
            package demo;
            // A thing.
            struct thing_t {
                int64_t utime; // not attached
                // sizes
                int32_t n, m;
                const int8_t A = 1, B = -2;
                const double PI = 3.14159;
                const int32_t MASK = 0x7fffffff;
                double grid[n][3][m];
                other_t o;
                pkg.far_t f;
            }
        "#;
        let s = parse(src, "t.lcm").unwrap();
        assert_eq!(s.len(), 1);
        let t = &s[0];
        assert_eq!(t.full_name(), "demo.thing_t");
        assert_eq!(t.comment.as_deref(), Some("A thing."));
        let names: Vec<_> = t.members.iter().map(|m| m.name.as_str()).collect();
        assert_eq!(names, ["utime", "n", "m", "grid", "o", "f"]);
        assert_eq!(t.members[1].comment.as_deref(), Some("not attached\nsizes"));
        assert_eq!(
            t.members[3].dims,
            vec![
                Dim::Var {
                    length_field: "n".into()
                },
                Dim::Const {
                    size: 3,
                    text: "3".into()
                },
                Dim::Var {
                    length_field: "m".into()
                },
            ]
        );
        assert_eq!(t.members[4].ty, TypeRef::Struct("demo.other_t".into()));
        assert_eq!(t.members[5].ty, TypeRef::Struct("pkg.far_t".into()));
        assert_eq!(t.constants.len(), 4);
        assert_eq!(integer_value(&t.constants[1].value), -2);
    }

    #[test]
    fn errors_name_file_line_and_problem() {
        let e = parse("struct a {\n  int32_t x\n}", "bad.lcm").unwrap_err();
        assert_eq!((e.file.as_str(), e.line), ("bad.lcm", 3));
        assert!(e.message.contains("expected ';'"), "{e}");

        let e = parse("struct a { const int8_t X = 300; }", "c.lcm").unwrap_err();
        assert!(e.message.contains("does not fit in int8_t"), "{e}");

        let e = parse("struct a { int32_t x; double x; }", "d.lcm").unwrap_err();
        assert!(e.message.contains("declared twice"), "{e}");

        let e = parse("struct a { double x[1.5]; }", "e.lcm").unwrap_err();
        assert!(e.message.contains("array size"), "{e}");

        let e = parse("struct a { /* open ", "f.lcm").unwrap_err();
        assert!(e.message.contains("unterminated"), "{e}");

        let e = parse("struct a { int32_t x;", "g.lcm").unwrap_err();
        assert!(e.message.contains("end of file"), "{e}");
    }
}
