"use strict";
// A real OPC UA Local Discovery Server (node-opcua's, from npm) for wired's tests.
//
//   node lds.js --port N --pki DIR [--host 127.0.0.1] [--unsecured-registration] [--accept-unknown]
//
// Prints one JSON line {"url": URL, "pid": N} once it listens; SIGTERM stops it.
// --unsecured-registration accepts RegisterServer over security None (OPC UA Part 4 wants a
// secured channel: off by default, as in node-opcua); --accept-unknown trusts any registrant's
// certificate (a plant's administrator moves certificates to PKI/trusted/certs instead).
const path = require("path");
const { OPCUADiscoveryServer } = require("node-opcua-server-discovery");
const { OPCUACertificateManager } = require("node-opcua-certificate-manager");

function option(name, fallback) {
    const at = process.argv.indexOf(name);
    return at >= 0 ? process.argv[at + 1] : fallback;
}

async function main() {
    const host = option("--host", "127.0.0.1");
    const port = Number(option("--port", "0"));
    const pki = option("--pki", null);
    if (!port || !pki) throw new Error("usage: node lds.js --port N --pki DIR");
    const accept = process.argv.includes("--accept-unknown");
    const certificates = new OPCUACertificateManager({
        name: "PKI",
        rootFolder: path.join(pki, "PKI"),
        automaticallyAcceptUnknownCertificate: accept,
    });
    await certificates.initialize();
    const server = new OPCUADiscoveryServer({
        port,
        hostname: host,
        serverCertificateManager: certificates,
        allowUnsecuredRegistration: process.argv.includes("--unsecured-registration"),
        automaticallyAcceptUnknownCertificate: accept,
    });
    await server.start();
    process.stdout.write(JSON.stringify({ url: server.getEndpointUrl(), pid: process.pid }) + "\n");
    const stop = async () => {
        await server.shutdown();
        process.exit(0);
    };
    process.on("SIGTERM", stop);
    process.on("SIGINT", stop);
}

main().catch((err) => {
    process.stderr.write(`lds.js: ${err && err.stack ? err.stack : err}\n`);
    process.exit(1);
});
