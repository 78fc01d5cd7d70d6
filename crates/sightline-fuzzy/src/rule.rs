//! The rule expression language, parsed once at load into a postfix program.
//!
//! A condition is built from `variable is Term` (or `variable is not Term`), `not`, `and`,
//! `or` and parentheses; `not` binds tightest, then `and`, then `or` (as in most languages), so
//! `a is X or b is Y and c is Z` means `a is X or (b is Y and c is Z)`. Keywords are
//! case-insensitive; variable and term names are identifiers (`[A-Za-z_][A-Za-z0-9_]*`) and
//! case-sensitive. A consequent is a single `output is Term`. Operators follow the paper
//! (Sec. III-B): `and` is min, `or` is max, `not x` is `1 - x`.

use crate::error::ConfigError;

/// One step of a compiled condition, run on a stack of memberships.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Op {
    /// Push the membership of input term number `usize` (in the engine's flat term table).
    Term(usize),
    /// Pop two, push their minimum.
    And,
    /// Pop two, push their maximum.
    Or,
    /// Pop one, push `1 - x`.
    Not,
}

/// A condition as written: `variable is term` leaves, combined by the operators.
#[derive(Clone, Debug, PartialEq)]
pub(crate) enum Expr {
    Is { variable: String, term: String },
    Not(Box<Expr>),
    And(Box<Expr>, Box<Expr>),
    Or(Box<Expr>, Box<Expr>),
}

impl Expr {
    /// Appends the postfix program of this expression, resolving each leaf with `resolve`.
    pub(crate) fn compile<E>(
        &self,
        program: &mut Vec<Op>,
        resolve: &mut impl FnMut(&str, &str) -> Result<usize, E>,
    ) -> Result<(), E> {
        match self {
            Expr::Is { variable, term } => program.push(Op::Term(resolve(variable, term)?)),
            Expr::Not(inner) => {
                inner.compile(program, resolve)?;
                program.push(Op::Not);
            }
            Expr::And(a, b) | Expr::Or(a, b) => {
                a.compile(program, resolve)?;
                b.compile(program, resolve)?;
                program.push(if matches!(self, Expr::And(..)) { Op::And } else { Op::Or });
            }
        }
        Ok(())
    }
}

/// The deepest stack `program` needs.
pub(crate) fn stack_depth(program: &[Op]) -> usize {
    let mut depth = 0usize;
    let mut deepest = 0;
    for op in program {
        match op {
            Op::Term(_) => depth += 1,
            Op::And | Op::Or => depth = depth.saturating_sub(1),
            Op::Not => {}
        }
        deepest = deepest.max(depth);
    }
    deepest
}

/// Runs a compiled condition on the input term memberships; `stack` is reused scratch.
pub(crate) fn run(program: &[Op], memberships: &[f64], stack: &mut Vec<f64>) -> f64 {
    stack.clear();
    for op in program {
        match *op {
            Op::Term(index) => stack.push(memberships[index]),
            Op::Not => {
                if let Some(top) = stack.last_mut() {
                    *top = 1.0 - *top;
                }
            }
            Op::And | Op::Or => {
                let (Some(b), Some(a)) = (stack.pop(), stack.pop()) else { return 0.0 };
                stack.push(if *op == Op::And { a.min(b) } else { a.max(b) });
            }
        }
    }
    stack.pop().unwrap_or(0.0)
}

#[derive(Clone, Debug, PartialEq)]
enum Token {
    Ident(String),
    Is,
    Not,
    And,
    Or,
    Open,
    Close,
}

/// A token with the character offset where it starts.
type Spanned = (Token, usize);

/// Parses text into an expression; `rule` (1-based) names the errors.
struct Parser<'a> {
    rule: usize,
    text: &'a str,
    tokens: Vec<Spanned>,
    next: usize,
}

impl<'a> Parser<'a> {
    fn new(rule: usize, text: &'a str) -> Result<Self, ConfigError> {
        let mut tokens = Vec::new();
        let mut chars = text.char_indices().peekable();
        while let Some(&(start, c)) = chars.peek() {
            if c.is_whitespace() {
                chars.next();
            } else if c == '(' || c == ')' {
                chars.next();
                tokens.push((if c == '(' { Token::Open } else { Token::Close }, start));
            } else if c.is_ascii_alphabetic() || c == '_' {
                let mut end = start;
                while let Some(&(i, c)) = chars.peek() {
                    if !(c.is_ascii_alphanumeric() || c == '_') {
                        break;
                    }
                    end = i + c.len_utf8();
                    chars.next();
                }
                let word = &text[start..end];
                let token = match word.to_ascii_lowercase().as_str() {
                    "is" => Token::Is,
                    "not" => Token::Not,
                    "and" => Token::And,
                    "or" => Token::Or,
                    _ => Token::Ident(word.to_owned()),
                };
                tokens.push((token, start));
            } else {
                return Err(syntax(rule, text, start, format!("unexpected character `{c}`")));
            }
        }
        Ok(Self { rule, text, tokens, next: 0 })
    }

    fn error(&self, message: impl Into<String>) -> ConfigError {
        let position = self.tokens.get(self.next).map_or(self.text.len(), |t| t.1);
        syntax(self.rule, self.text, position, message.into())
    }

    fn peek(&self) -> Option<&Token> {
        self.tokens.get(self.next).map(|t| &t.0)
    }

    fn eat(&mut self, token: &Token) -> bool {
        let found = self.peek() == Some(token);
        if found {
            self.next += 1;
        }
        found
    }

    fn ident(&mut self, what: &str) -> Result<String, ConfigError> {
        match self.peek() {
            Some(Token::Ident(name)) => {
                let name = name.clone();
                self.next += 1;
                Ok(name)
            }
            _ => Err(self.error(format!("expected {what}"))),
        }
    }

    fn finish(&self) -> Result<(), ConfigError> {
        match self.peek() {
            None => Ok(()),
            Some(_) => Err(self.error("unexpected text after the end of the expression")),
        }
    }

    fn or(&mut self) -> Result<Expr, ConfigError> {
        let mut left = self.and()?;
        while self.eat(&Token::Or) {
            left = Expr::Or(Box::new(left), Box::new(self.and()?));
        }
        Ok(left)
    }

    fn and(&mut self) -> Result<Expr, ConfigError> {
        let mut left = self.unary()?;
        while self.eat(&Token::And) {
            left = Expr::And(Box::new(left), Box::new(self.unary()?));
        }
        Ok(left)
    }

    fn unary(&mut self) -> Result<Expr, ConfigError> {
        if self.eat(&Token::Not) {
            return Ok(Expr::Not(Box::new(self.unary()?)));
        }
        if self.eat(&Token::Open) {
            let inner = self.or()?;
            if !self.eat(&Token::Close) {
                return Err(self.error("expected `)`"));
            }
            return Ok(inner);
        }
        self.is()
    }

    /// `variable is [not] Term`.
    fn is(&mut self) -> Result<Expr, ConfigError> {
        let variable = self.ident("a variable name, `not` or `(`")?;
        if !self.eat(&Token::Is) {
            return Err(self.error(format!("expected `is` after `{variable}`")));
        }
        let negated = self.eat(&Token::Not);
        let term = self.ident("a term name")?;
        let leaf = Expr::Is { variable, term };
        Ok(if negated { Expr::Not(Box::new(leaf)) } else { leaf })
    }
}

fn syntax(rule: usize, text: &str, position: usize, message: String) -> ConfigError {
    ConfigError::RuleSyntax { rule, text: text.to_owned(), position, message }
}

/// Parses a rule condition; `rule` is the rule's 1-based number in the file.
pub(crate) fn parse_condition(rule: usize, text: &str) -> Result<Expr, ConfigError> {
    let mut parser = Parser::new(rule, text)?;
    if parser.peek().is_none() {
        return Err(parser.error("empty condition"));
    }
    let expr = parser.or()?;
    parser.finish()?;
    Ok(expr)
}

/// Parses a consequent `output is Term` into `(output, term)`.
pub(crate) fn parse_consequent(rule: usize, text: &str) -> Result<(String, String), ConfigError> {
    let mut parser = Parser::new(rule, text)?;
    let variable = parser.ident("an output name")?;
    if !parser.eat(&Token::Is) {
        return Err(parser.error(format!("expected `is` after `{variable}`")));
    }
    let term = parser.ident("a term name")?;
    parser.finish()?;
    Ok((variable, term))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn is(variable: &str, term: &str) -> Expr {
        Expr::Is { variable: variable.into(), term: term.into() }
    }

    #[test]
    fn precedence_not_and_or() {
        let e = parse_condition(1, "a is X or NOT b is Y and (c is Z or d is not W)").unwrap();
        let expected = Expr::Or(
            Box::new(is("a", "X")),
            Box::new(Expr::And(
                Box::new(Expr::Not(Box::new(is("b", "Y")))),
                Box::new(Expr::Or(Box::new(is("c", "Z")), Box::new(Expr::Not(Box::new(is("d", "W")))))),
            )),
        );
        assert_eq!(e, expected);
    }

    #[test]
    fn runs_min_max_complement() {
        let e = parse_condition(1, "a is X and (b is Y or not c is Z)").unwrap();
        let names = ["a.X", "b.Y", "c.Z"];
        let mut program = Vec::new();
        e.compile(&mut program, &mut |v: &str, t: &str| names.iter().position(|n| *n == format!("{v}.{t}")).ok_or(()))
            .unwrap();
        assert_eq!(stack_depth(&program), 3);
        let mut stack = Vec::new();
        // min(0.7, max(0.2, 1 - 0.9)) = 0.2
        assert_eq!(run(&program, &[0.7, 0.2, 0.9], &mut stack), 0.2);
        // min(0.7, max(0.2, 1 - 0.25)) = 0.7
        assert_eq!(run(&program, &[0.7, 0.2, 0.25], &mut stack), 0.7);
    }

    #[test]
    fn syntax_errors_say_where() {
        for (text, position) in
            [("a is", 4), ("a X", 2), ("(a is X", 7), ("a is X b is Y", 7), ("", 0), ("a is X & b", 7)]
        {
            match parse_condition(3, text) {
                Err(ConfigError::RuleSyntax { rule: 3, position: p, .. }) => assert_eq!(p, position, "{text}"),
                other => panic!("{text}: {other:?}"),
            }
        }
        assert_eq!(parse_consequent(1, "lock is High").unwrap(), ("lock".into(), "High".into()));
        assert!(matches!(parse_consequent(2, "lock is High and x is Y"), Err(ConfigError::RuleSyntax { .. })));
    }

    proptest::proptest! {
        /// Any text, including words of the language in any order, parses or is refused
        /// without panicking.
        #[test]
        fn any_text_parses_or_is_refused(
            words in proptest::collection::vec(
                proptest::prop_oneof![
                    proptest::strategy::Just("is".to_owned()),
                    proptest::strategy::Just("not".to_owned()),
                    proptest::strategy::Just("and".to_owned()),
                    proptest::strategy::Just("or".to_owned()),
                    proptest::strategy::Just("(".to_owned()),
                    proptest::strategy::Just(")".to_owned()),
                    "[a-zA-Z_][a-zA-Z0-9_]{0,3}",
                    "\\PC{0,3}",
                ],
                0..12,
            )
        ) {
            let text = words.join(" ");
            let _ = parse_condition(1, &text);
            let _ = parse_consequent(1, &text);
        }
    }
}
