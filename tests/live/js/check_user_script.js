// Type-check a Foxglove user script the way Foxglove treats it, with the TypeScript
// compiler: compile it (strict), find the default export's return type, drop the one
// `| undefined` Foxglove allows there, and walk the output type by Foxglove's rules:
// no union anywhere (Foxglove: "Unions are not allowed in return type"), no optional
// property (an optional property is a union with undefined), only number, string,
// boolean, arrays and nested object types. Prints one JSON line per script:
// {diagnostics, errors, fields}.
// Usage: node check_user_script.js SCRIPT.ts ...   (typescript found through NODE_PATH)
"use strict";
const ts = require("typescript");

const files = process.argv.slice(2);
const options = {
  strict: true,
  noEmit: true,
  target: ts.ScriptTarget.ES2020,
  module: ts.ModuleKind.ES2020,
  lib: ["lib.es2020.d.ts"],
  types: [],
};
const program = ts.createProgram(files, options);
const checker = program.getTypeChecker();

function isBoolean(type) {
  return (type.flags & ts.TypeFlags.Boolean) !== 0 || (type.flags & ts.TypeFlags.BooleanLiteral) !== 0;
}

function walk(type, path, errors, fields, source) {
  if (type.isUnion() && !isBoolean(type)) {
    errors.push(`${path || "Output"}: Unions are not allowed in return type (${checker.typeToString(type)})`);
    return;
  }
  if (isBoolean(type)) return void (fields[path] = "boolean");
  if (type.flags & ts.TypeFlags.Number) return void (fields[path] = "number");
  if (type.flags & ts.TypeFlags.String) return void (fields[path] = "string");
  if (checker.isArrayType(type)) {
    return walk(checker.getTypeArguments(type)[0], `${path}[]`, errors, fields, source);
  }
  if (type.flags & ts.TypeFlags.Object) {
    for (const prop of checker.getPropertiesOfType(type)) {
      const where = path ? `${path}.${prop.name}` : prop.name;
      if (prop.flags & ts.SymbolFlags.Optional) {
        errors.push(`${where}: optional fields are not allowed (a union with undefined)`);
        continue;
      }
      walk(checker.getTypeOfSymbolAtLocation(prop, source), where, errors, fields, source);
    }
    return;
  }
  errors.push(`${path}: unsupported type ${checker.typeToString(type)}`);
}

for (const file of files) {
  const source = program.getSourceFile(file);
  const diagnostics = ts
    .getPreEmitDiagnostics(program, source)
    .map((d) => ts.flattenDiagnosticMessageText(d.messageText, "\n"));
  const errors = [];
  const fields = {};
  const moduleSymbol = checker.getSymbolAtLocation(source);
  const exported = moduleSymbol ? checker.getExportsOfModule(moduleSymbol) : [];
  const main = exported.find((s) => s.name === "default");
  if (!main) {
    errors.push("no default export (Foxglove runs the default-exported function)");
  } else {
    const type = checker.getTypeOfSymbolAtLocation(main, source);
    const [signature] = type.getCallSignatures();
    let output = checker.getReturnTypeOfSignature(signature);
    if (output.isUnion()) {
      // Foxglove allows `Output | undefined` (no message) as the return type, nothing else
      const kept = output.types.filter((t) => !(t.flags & ts.TypeFlags.Undefined));
      output = kept.length === 1 ? kept[0] : output;
    }
    walk(output, "", errors, fields, source);
  }
  process.stdout.write(JSON.stringify({ diagnostics, errors, fields }) + "\n");
}
