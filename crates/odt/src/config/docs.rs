//! The parameters' documentation, generated from the [`schema`](super::schema): the table of
//! `docs/configuration.md` and the comments of `config/params.yaml` (its values kept).
//! `odt-dev docs` writes both; a test checks that they are current.

use super::params::{ParamValue, Parameters};
use super::schema::{expanded, value_yaml, Described, Unit, GROUPS, SCHEMA};

/// The line before the generated table in `docs/configuration.md`.
pub const TABLE_START: &str =
    "<!-- The table is generated from crates/odt/src/config/schema.rs by `odt-dev docs`; do not edit it. -->";
/// The line after it.
pub const TABLE_END: &str = "<!-- End of the generated table. -->";

const WIDTH: usize = 118;

const HEADER: &str = "\
ODT's one configuration: the ROS 2 parameters file of the node `odt`, read by `odt run` and by every \
subcommand (`--params-file FILE`; flags and `-p NAME:=VALUE` override it). An unknown or mistyped parameter \
is an error. Relative paths are relative to this file's directory. Units: metres, radians, seconds. `/**` \
applies the section to the node whatever it is called and wherever (`--ros-args -r __node:=NAME -r \
__ns:=/NS`); as rcl matches sections, `odt:` would apply to /odt only and `/robot1/odt:` to /robot1/odt \
only. Generated from crates/odt/src/config/schema.rs by `odt-dev docs`: change the comments there, the values here.";

/// A parameter's name as the documentation writes it: a template's `*` as `NAME`.
fn documented_name(param: &dyn Described) -> String {
    param.name().replacen('*', "NAME", 1)
}

fn with_unit(text: String, unit: Unit) -> String {
    match unit {
        Unit::None => text,
        unit => format!("{text} {}", unit.symbol()),
    }
}

/// The default as the documentation writes it: the value with its unit, or the parameter it
/// inherits (`quote` around names and values).
fn default_text(param: &dyn Described, quote: &str) -> String {
    match param.inherits() {
        Some(from) => format!("as {quote}{from}{quote}"),
        None => with_unit(
            format!("{quote}{}{quote}", param.default_yaml()),
            param.unit(),
        ),
    }
}

/// The table of every parameter, as Markdown.
pub fn markdown_table() -> String {
    let mut table =
        String::from("| parameter | type | default | valid | meaning |\n|---|---|---|---|---|\n");
    for param in SCHEMA {
        let default = default_text(*param, "`");
        table.push_str(&format!(
            "| `{}` | {} | {default} | {} | {} |\n",
            documented_name(*param),
            param.ros_type().name(),
            param.constraint().unwrap_or_default(),
            param.description().replace('|', "\\|"),
        ));
    }
    table
}

/// `page` with its generated table replaced by the current one; `None` when it has no
/// [`TABLE_START`] ... [`TABLE_END`] lines.
pub fn with_table(page: &str) -> Option<String> {
    let start = page.find(TABLE_START)? + TABLE_START.len();
    let end = start + page[start..].find(TABLE_END)?;
    Some(format!(
        "{}\n\n{}\n{}",
        &page[..start],
        markdown_table(),
        &page[end..]
    ))
}

/// `text` as comment lines at `indent`, wrapped at the file's width.
fn comment(text: &str, indent: usize) -> String {
    let mut out = String::new();
    let mut line = String::new();
    for word in text.split_whitespace() {
        if !line.is_empty() && indent + 2 + line.len() + 1 + word.len() > WIDTH {
            out.push_str(&format!("{:indent$}# {line}\n", ""));
            line.clear();
        }
        if !line.is_empty() {
            line.push(' ');
        }
        line.push_str(word);
    }
    if !line.is_empty() {
        out.push_str(&format!("{:indent$}# {line}\n", ""));
    }
    out
}

/// The params file: every parameter with its comment from the schema, at its value in `values`
/// (the default where it has none).
pub fn params_file(values: &Parameters) -> String {
    let mut out = comment(HEADER, 0);
    out.push_str("/**:\n  ros__parameters:\n");
    let mut open: Vec<String> = Vec::new();
    let entries = |list: &str| match values.get(list) {
        Some(ParamValue::StringArray(names)) => names.clone(),
        _ => Vec::new(),
    };
    for (name, param) in expanded(entries) {
        let keys: Vec<&str> = name.split('.').collect();
        let (leaf, parents) = keys.split_last().unwrap_or((&"", &[]));
        let common = open
            .iter()
            .zip(parents.iter())
            .take_while(|(a, b)| a == b)
            .count();
        open.truncate(common);
        for key in &parents[common..] {
            let indent = 4 + 2 * open.len();
            let group = if open.is_empty() {
                key.to_string()
            } else {
                format!("{}.{key}", open.join("."))
            };
            if let Some((_, text)) = GROUPS.iter().find(|(g, _)| *g == group) {
                out.push_str(&comment(text, indent));
            }
            out.push_str(&format!("{:indent$}{key}:\n", ""));
            open.push(key.to_string());
        }
        let indent = 4 + 2 * open.len();
        let mut facts = format!("Default {}", default_text(param, ""));
        if let Some(constraint) = param.constraint() {
            facts.push_str(&format!(", {constraint}"));
        }
        out.push_str(&comment(
            &format!("{} {facts}.", param.description()),
            indent,
        ));
        let value = values
            .get(&name)
            .map_or_else(|| param.default_yaml(), value_yaml);
        out.push_str(&format!("{:indent$}{leaf}: {value}\n", ""));
    }
    out
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::*;
    use crate::config::{Config, NODE_NAME};

    #[test]
    fn the_generated_file_reads_back_as_the_values_it_was_made_from() {
        let mut values = Parameters::default();
        values
            .read_str(
                "/**:\n  ros__parameters:\n    robot:\n      urdf: r.urdf\n    map:\n      cad:\n        \
                 models: [a, b]\n        b:\n          file: b.stl\n          scale: [0.001, 0.001, 0.001]\n        \
                 a:\n          file: a.obj\n    world_frame: cell\n",
                Path::new("p.yaml"),
                NODE_NAME,
            )
            .unwrap();
        let text = params_file(&values);
        let mut again = Parameters::default();
        again
            .read_str(&text, Path::new("p.yaml"), NODE_NAME)
            .unwrap();
        for (name, value, _) in values.iter() {
            assert_eq!(again.get(name), Some(value), "{name}");
        }
        let config = Config::from_parameters(again).unwrap();
        let models: Vec<&str> = config
            .map
            .cad_models
            .iter()
            .map(|m| m.name.as_str())
            .collect();
        assert_eq!(models, ["a", "b"]);
        assert_eq!(config.map.cad_models[1].scale.x, 0.001);
        assert!(
            text.contains("      # Edge of a cell. Default 0.05 m, > 0.\n      resolution: 0.05\n")
        );
        assert!(text.lines().all(|l| l.chars().count() <= WIDTH), "{text}");
    }

    #[test]
    fn the_table_names_every_parameter_once() {
        let table = markdown_table();
        assert_eq!(table.lines().count(), SCHEMA.len() + 2);
        assert!(
            table.contains("| `map.cad.NAME.file` | string | `\"\"` |"),
            "{table}"
        );
        assert!(
            table.contains("| `map.resolution` | double | `0.05` m | > 0 |"),
            "{table}"
        );
    }
}
