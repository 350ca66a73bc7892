//! docs/mcap-schema.md shows the very schemas the writer stores.

use strut_io::TopicKind;

#[test]
fn the_format_document_holds_the_writer_schemas() {
    let doc_path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../docs/mcap-schema.md");
    let doc = std::fs::read_to_string(doc_path).expect("docs/mcap-schema.md");
    for kind in TopicKind::ALL {
        let heading = format!("### `{}`\n\n```json\n", kind.schema_name());
        let start = doc
            .find(&heading)
            .unwrap_or_else(|| panic!("no section for {}", kind.schema_name()))
            + heading.len();
        let end = start + doc[start..].find("\n```").expect("closing fence");
        let in_doc: serde_json::Value =
            serde_json::from_str(&doc[start..end]).expect("doc schema is JSON");
        let in_code: serde_json::Value =
            serde_json::from_str(kind.schema()).expect("schema is JSON");
        assert_eq!(in_doc, in_code, "{}", kind.schema_name());
        assert!(
            doc.contains(&format!("`/S/{}`", kind.suffix())),
            "topic /S/{} undocumented",
            kind.suffix()
        );
    }
}
