"use strict";
// A robot and a gripper on node-opcua, written from docs/information-model.md (model 1.0)
// and the published capability types alone: no code of wired's is used. Rule numbers
// (IM-n) say which rule each part implements.
//
//   node actors.js --state DIR --types DIR [--host 127.0.0.1]
//
// Starts two servers on port 0 and prints one JSON line {"robot": URL, "gripper": URL, "pid": N}.
// SIGUSR2 restarts both servers on the same ports (the wires come back from DIR, IM-41);
// SIGTERM stops them.
const fs = require("fs");
const path = require("path");
const opcua = require("node-opcua");

const {
    Variant,
    OPCUAServer,
    OPCUAClient,
    OPCUACertificateManager,
    DataType,
    VariantArrayType,
    StatusCodes,
    NodeClass,
    BrowseDirection,
    AttributeIds,
    MessageSecurityMode,
    SecurityPolicy,
    ModelChangeStructureDataType,
    coerceNodeId,
    resolveNodeId,
} = opcua;

const WIRING_TYPE = "urn:wired:capability:wiring:1";
const GRIPPER_TYPE = "urn:example:capability:gripper:1";
const CONNECT_BUDGET_MS = 2000; // IM-27: 2 s to connect, 2 s to inspect, under the caller's 5 s
const INSPECT_BUDGET_MS = 2000;
const SET_WIRING_ARGS = ["LocalCapabilityId", "RemoteCapabilityId", "RemoteEndpoint", "RemoteNodeId", "RemoteRole"];
const CLEAR_WIRING_ARGS = ["LocalCapabilityId", "RemoteEndpoint", "RemoteNodeId"];

function option(name, fallback) {
    const at = process.argv.indexOf(name);
    return at >= 0 ? process.argv[at + 1] : fallback;
}

// ------------------------------------------------------------- published types (IM-43..45)

function loadTypes(folder) {
    const types = new Map();
    for (const name of fs.readdirSync(folder)) {
        if (name.endsWith(".capability.json")) {
            const doc = JSON.parse(fs.readFileSync(path.join(folder, name), "utf8"));
            types.set(doc.type, doc);
        }
    }
    return types;
}

function compatible(types, a, b) {
    if (a === b) return true; // IM-10: exact strings
    const one = types.get(a);
    const other = types.get(b);
    return Boolean((one && (one.compatibleWith || []).includes(b)) || (other && (other.compatibleWith || []).includes(a)));
}

// ------------------------------------------------------------- endpoints and NodeIds (IM-15, IM-16)

const ENDPOINT = /^opc\.tcp:\/\/(\[[^\]]+\]|[^/:\[\]]+):(\d{1,5})(\/.*)?$/i;

function normalEndpoint(url) {
    const m = ENDPOINT.exec(url);
    if (!m) return null;
    const port = Number(m[2]);
    if (port < 1 || port > 65535) return null;
    const pathPart = (m[3] || "").replace(/\/+$/, "");
    return `opc.tcp://${m[1].toLowerCase()}:${port}${pathPart}`;
}

const NODE_ID = /^(?:(?:ns=(\d+)|nsu=([^;]+));)?([isgb])=(.+)$/s;

function parseNodeId(text) {
    const m = NODE_ID.exec(text);
    if (!m) return null;
    const [, ns, uri, kind, id] = m;
    if (kind === "i" && !/^\d+$/.test(id)) return null;
    return { ns: ns === undefined ? (uri === undefined ? 0 : null) : Number(ns), uri: uri ?? null, rest: `${kind}=${id}` };
}

class Refusal extends Error {
    constructor(code, argument, message) {
        super(message);
        this.code = code;
        this.argument = argument;
    }
}

function withTimeout(promise, ms, what) {
    let timer;
    return Promise.race([
        promise,
        new Promise((_, reject) => {
            timer = setTimeout(() => reject(new Error(`${what}: no answer within ${ms} ms`)), ms);
        }),
    ]).finally(() => clearTimeout(timer));
}

// ------------------------------------------------------------- the internal wiring client

async function children(session, nodeId, direction = BrowseDirection.Forward) {
    const result = await session.browse({
        nodeId,
        browseDirection: direction,
        referenceTypeId: "HierarchicalReferences",
        includeSubtypes: true,
        nodeClassMask: 0,
        resultMask: 63,
    });
    if (result.statusCode !== StatusCodes.Good) throw new Refusal(StatusCodes.BadNodeIdUnknown, 3, "cannot browse");
    const found = new Map();
    for (const ref of result.references || []) {
        if (!found.has(ref.browseName.name)) found.set(ref.browseName.name, ref);
    }
    return found;
}

async function readValue(session, nodeId) {
    const value = await session.read({ nodeId, attributeId: AttributeIds.Value });
    return value.value;
}

// Steps 6 to 12 of IM-21: connect, then inspect the remote node.
async function checkRemote(context, local, wire) {
    const client = OPCUAClient.create({
        applicationName: "wired-node-opcua-wiring-client",
        endpointMustExist: false,
        securityMode: MessageSecurityMode.None,
        securityPolicy: SecurityPolicy.None,
        connectionStrategy: { maxRetry: 0, initialDelay: 50, maxDelay: 100 },
        requestedSessionTimeout: 10000,
        defaultTransactionTimeout: INSPECT_BUDGET_MS,
        clientCertificateManager: context.clientCertificates,
    });
    let session = null;
    try {
        try {
            await withTimeout(
                (async () => {
                    await client.connect(wire.normalEndpoint);
                    session = await client.createSession();
                })(),
                CONNECT_BUDGET_MS,
                "connect",
            );
        } catch (error) {
            throw new Refusal(StatusCodes.BadCommunicationError, 2, `cannot reach ${wire.endpoint}: ${error.message}`);
        }
        return await withTimeout(inspect(context, session, local, wire), INSPECT_BUDGET_MS, "inspect").catch((error) => {
            if (error instanceof Refusal) throw error;
            throw new Refusal(StatusCodes.BadCommunicationError, 2, `${wire.endpoint} failed during the check: ${error.message}`);
        });
    } finally {
        try {
            if (session) await withTimeout(session.close(), 1000, "close");
        } catch (_) {
            /* the check has its answer */
        }
        try {
            await withTimeout(client.disconnect(), 1000, "disconnect");
        } catch (_) {
            /* same */
        }
    }
}

async function inspect(context, session, local, wire) {
    const parsed = parseNodeId(wire.nodeId);
    let ns = parsed.ns;
    if (parsed.uri !== null) {
        const namespaces = await readValue(session, resolveNodeId("i=2255"));
        ns = (namespaces.value || []).indexOf(parsed.uri);
        if (ns < 0) throw new Refusal(StatusCodes.BadNodeIdUnknown, 3, `no namespace ${parsed.uri} there`);
    }
    const nodeId = coerceNodeId(`ns=${ns};${parsed.rest}`);
    const name = await session.read({ nodeId, attributeId: AttributeIds.BrowseName });
    if (name.statusCode.value === StatusCodes.BadNodeIdUnknown.value) {
        throw new Refusal(StatusCodes.BadNodeIdUnknown, 3, `${wire.nodeId} does not exist`);
    }
    const kids = await children(session, nodeId);
    let dialect;
    let names;
    if (kids.has("Id") && kids.has("Type") && kids.has("Provided")) {
        dialect = "native";
        names = ["Id", "Type", "Provided"];
    } else if (name.value.value && name.value.value.name === "CAPABILITY" && kids.has("ID") && kids.has("TYPE") && kids.has("ROLE")) {
        dialect = "prototype";
        names = ["ID", "TYPE", "ROLE"];
    } else {
        throw new Refusal(StatusCodes.BadTypeMismatch, 3, `${wire.nodeId} is not a capability`); // IM-49
    }
    const [id, type, direction] = await Promise.all(names.map((n) => readValue(session, kids.get(n).nodeId)));
    if (id.dataType !== DataType.String || type.dataType !== DataType.String) {
        throw new Refusal(StatusCodes.BadTypeMismatch, 3, "malformed Id or Type");
    }
    let provided;
    if (dialect === "native") {
        if (direction.dataType !== DataType.Boolean) throw new Refusal(StatusCodes.BadTypeMismatch, 3, "Provided is not a Boolean");
        provided = direction.value;
    } else if (direction.value === "Provided" || direction.value === "Required") {
        provided = direction.value === "Provided";
    } else {
        throw new Refusal(StatusCodes.BadTypeMismatch, 3, "ROLE is not a role");
    }
    if (id.value !== wire.capabilityId) throw new Refusal(StatusCodes.BadTypeMismatch, 1, `it is ${id.value}`);
    if (provided === local.provided) throw new Refusal(StatusCodes.BadTypeMismatch, 3, "same direction");
    if (!compatible(context.types, local.type, type.value)) throw new Refusal(StatusCodes.BadTypeMismatch, 3, `type ${type.value}`);
    if (!local.provided) await resolveMembers(context, session, nodeId, kids, dialect, local.type);
}

// IM-45: through ImplementedBy if given, else the capability's children, then the actor's.
async function resolveMembers(context, session, nodeId, kids, dialect, type) {
    const definition = context.types.get(type);
    const wanted = definition ? definition.members : [];
    if (!wanted.length) return;
    const candidates = new Map();
    if (dialect === "native" && kids.has("ImplementedBy")) {
        const listed = await readValue(session, kids.get("ImplementedBy").nodeId);
        for (const target of listed.value || []) {
            const [bn, nc] = await Promise.all([
                session.read({ nodeId: target, attributeId: AttributeIds.BrowseName }),
                session.read({ nodeId: target, attributeId: AttributeIds.NodeClass }),
            ]);
            if (bn.value.value && !candidates.has(bn.value.value.name)) candidates.set(bn.value.value.name, { nodeClass: nc.value.value, nodeId: target });
        }
    } else {
        for (const [n, ref] of kids) candidates.set(n, ref);
        const [folder] = (await children(session, nodeId, BrowseDirection.Inverse)).values();
        if (folder) {
            const [actor] = (await children(session, folder.nodeId, BrowseDirection.Inverse)).values();
            if (actor) {
                for (const [n, ref] of await children(session, actor.nodeId)) if (!candidates.has(n)) candidates.set(n, ref);
            }
        }
    }
    for (const member of wanted) {
        const found = candidates.get(member.browseName);
        if (found === undefined || NodeClass[found.nodeClass] !== member.nodeClass) {
            throw new Refusal(StatusCodes.BadTypeMismatch, 3, `lacks the ${member.nodeClass} ${member.browseName}`); // IM-23
        }
    }
    for (const member of wanted) {
        const why = await signatureMismatch(session, member, candidates.get(member.browseName).nodeId);
        if (why) throw new Refusal(StatusCodes.BadTypeMismatch, 3, why); // IM-50
    }
}

// IM-50: the built-in types by their NodeId in namespace 0 (i=1 to i=21).
const BUILT_IN = ["Boolean", "SByte", "Byte", "Int16", "UInt16", "Int32", "UInt32", "Int64", "UInt64", "Float", "Double", "String", "DateTime", "Guid", "ByteString", "XmlElement", "NodeId", "ExpandedNodeId", "StatusCode", "QualifiedName", "LocalizedText"];

// A data type by the built-in type it is or derives from (HasSubtype upwards, on the remote).
async function builtInName(session, dataType) {
    let current = dataType;
    for (let depth = 0; depth < 16; depth++) {
        if (current.namespace === 0 && typeof current.value === "number" && current.value >= 1 && current.value <= BUILT_IN.length) {
            return BUILT_IN[current.value - 1];
        }
        const result = await session.browse({
            nodeId: current,
            browseDirection: BrowseDirection.Inverse,
            referenceTypeId: "HasSubtype",
            includeSubtypes: false,
            nodeClassMask: 0,
            resultMask: 63,
        });
        const parent = (result.references || [])[0];
        if (!parent) break;
        current = parent.nodeId;
    }
    return dataType.toString(); // a structure, an enumeration, an abstract type: no built-in
}

// Why the remote member's signature is not the definition's, or null when it is (IM-50).
async function signatureMismatch(session, member, nodeId) {
    if (member.nodeClass === "Variable") {
        if (!member.dataType) return null;
        const read = await session.read({ nodeId, attributeId: AttributeIds.DataType });
        const name = await builtInName(session, read.value.value);
        return name === member.dataType ? null : `variable ${member.browseName} is of data type ${name}, not ${member.dataType}`;
    }
    if (member.nodeClass !== "Method") return null;
    const properties = await children(session, nodeId);
    for (const [property, wanted] of [["InputArguments", member.inputArguments || []], ["OutputArguments", member.outputArguments || []]]) {
        const found = [];
        if (properties.has(property)) {
            const value = (await readValue(session, properties.get(property).nodeId)).value;
            for (const argument of Array.isArray(value) ? value : value ? [value] : []) {
                found.push({ name: argument.name || "", dataType: await builtInName(session, argument.dataType) });
            }
        }
        const same = found.length === wanted.length && wanted.every((w, i) => w.name === found[i].name && w.dataType === found[i].dataType);
        if (!same) {
            const listed = (args) => `(${args.map((a) => `${a.name}: ${a.dataType}`).join(", ")})`;
            return `method ${member.browseName}: ${property} are ${listed(found)}, not ${listed(wanted)}`;
        }
    }
    return null;
}

// ------------------------------------------------------------- an actor's address space

function property(namespace, parent, name, dataType, value, arrayType) {
    return namespace.addVariable({
        propertyOf: parent,
        browseName: name,
        nodeId: `s=${parent.nodeId.value}/${name}`,
        dataType,
        valueRank: arrayType ? 1 : -1,
        value: { dataType, arrayType: arrayType || VariantArrayType.Scalar, value },
    });
}

function folder(namespace, parent, name, nodeId, reference = "componentOf") {
    return namespace.addObject({ [reference]: parent, browseName: name, nodeId, typeDefinition: "FolderType" });
}

function stringArguments(names) {
    return names.map((name) => ({ name, dataType: DataType.String, valueRank: -1, description: name }));
}

class Actor {
    constructor(context, server, name) {
        this.context = context;
        this.server = server;
        this.addressSpace = server.engine.addressSpace;
        this.namespace = this.addressSpace.getOwnNamespace();
        this.capabilities = new Map();
        this.node = this.namespace.addObject({ organizedBy: this.addressSpace.rootFolder.objects, browseName: name, nodeId: `s=${name}` });
        // IM-1, IM-3: the Capabilities folder under the actor, capabilities organised by it.
        this.folder = folder(this.namespace, this.node, "Capabilities", `s=${name}/Capabilities`, "organizedBy");
    }

    capability(id, type, provided, extra = {}) {
        const node = this.namespace.addObject({ organizedBy: this.folder, browseName: id, nodeId: `s=${this.node.browseName.name}/${id}` }); // IM-6
        property(this.namespace, node, "Id", DataType.String, id); // IM-4
        property(this.namespace, node, "Type", DataType.String, type);
        property(this.namespace, node, "Provided", DataType.Boolean, provided);
        if (extra.maxWirings !== undefined) property(this.namespace, node, "MaxWirings", DataType.UInt32, extra.maxWirings); // IM-9
        if (extra.implementedBy) property(this.namespace, node, "ImplementedBy", DataType.NodeId, extra.implementedBy.map((n) => n.nodeId), VariantArrayType.Array); // IM-8
        const wirings = folder(this.namespace, node, "Wirings", `s=${node.nodeId.value}/Wirings`);
        const capability = { id, type, provided, node, wirings, wires: new Map(), objects: new Map(), maxWirings: extra.maxWirings, counter: 0 };
        this.capabilities.set(id, capability);
        return capability;
    }

    wiringEndpoint() {
        // IM-17, IM-18: one Wiring capability, Provided = true, methods as HasComponent.
        // IM-5, IM-6: an Id unique on the server, and the browse name equal to it.
        const id = `${this.node.browseName.name}Wiring`;
        const wiring = this.namespace.addObject({ organizedBy: this.folder, browseName: id, nodeId: `s=${this.node.browseName.name}/Wiring` });
        property(this.namespace, wiring, "Id", DataType.String, id);
        property(this.namespace, wiring, "Type", DataType.String, WIRING_TYPE);
        property(this.namespace, wiring, "Provided", DataType.Boolean, true);
        folder(this.namespace, wiring, "Wirings", `s=${wiring.nodeId.value}/Wirings`);
        const set = this.namespace.addMethod(wiring, {
            browseName: "SetWiring",
            nodeId: `s=${wiring.nodeId.value}/SetWiring`,
            inputArguments: stringArguments(SET_WIRING_ARGS),
            outputArguments: [],
        });
        const clear = this.namespace.addMethod(wiring, {
            browseName: "ClearWiring",
            nodeId: `s=${wiring.nodeId.value}/ClearWiring`,
            inputArguments: stringArguments(CLEAR_WIRING_ARGS),
            outputArguments: [],
        });
        set.bindMethod(this.answer(SET_WIRING_ARGS.length, (args) => this.setWiring(args)));
        clear.bindMethod(this.answer(CLEAR_WIRING_ARGS.length, (args) => this.clearWiring(args)));
    }

    // IM-28, IM-29: Good without outputs, or the Bad code with InputArgumentResults.
    answer(count, operation) {
        return async (inputArguments, context) => {
            try {
                const args = [];
                for (let i = 0; i < count; i++) {
                    const v = inputArguments[i];
                    if (!v || (v.dataType !== DataType.String && v.dataType !== DataType.Null)) {
                        throw new Refusal(StatusCodes.BadInvalidArgument, i, `argument ${i} is not a String`);
                    }
                    args.push(v.value || "");
                }
                await operation(args);
                return { statusCode: StatusCodes.Good, outputArguments: [] };
            } catch (error) {
                const refusal = error instanceof Refusal ? error : new Refusal(StatusCodes.BadInternalError, null, String(error));
                if (!(error instanceof Refusal)) console.error(error);
                const marks = [];
                for (let i = 0; i < count; i++) marks.push(i === refusal.argument ? StatusCodes.BadInvalidArgument : StatusCodes.Good);
                return { statusCode: refusal.code, outputArguments: [], inputArgumentResults: marks };
            }
        };
    }

    local(id) {
        const capability = this.capabilities.get(id); // IM-19: this actor's, never the Wiring one
        if (!capability) throw new Refusal(StatusCodes.BadInvalidArgument, 0, `${id} is not a capability of this actor`);
        return capability;
    }

    async setWiring([localId, capabilityId, endpoint, nodeId, role]) {
        // IM-21 steps 2 to 4 need no network.
        if (!capabilityId) throw new Refusal(StatusCodes.BadInvalidArgument, 1, "empty RemoteCapabilityId");
        const normal = normalEndpoint(endpoint);
        if (!normal) throw new Refusal(StatusCodes.BadInvalidArgument, 2, `${endpoint} is not opc.tcp://host:port`);
        if (!parseNodeId(nodeId)) throw new Refusal(StatusCodes.BadInvalidArgument, 3, `${nodeId} is not a NodeId`);
        const capability = this.local(localId);
        const key = `${normal} ${nodeId}`; // IM-16
        if (capability.provided && capability.maxWirings !== undefined && !capability.wires.has(key) && capability.wires.size >= capability.maxWirings) {
            throw new Refusal(StatusCodes.BadTooManyOperations, 0, "MaxWirings reached"); // IM-35
        }
        const wire = { capabilityId, endpoint, nodeId, role, normalEndpoint: normal };
        await checkRemote(this.context, capability, wire);
        const wires = capability.provided ? new Map(capability.wires) : new Map(); // IM-25, IM-26
        const old = capability.wires.get(key);
        wires.set(key, wire);
        if (old && wires.size === capability.wires.size && ["capabilityId", "endpoint", "role"].every((k) => old[k] === wire[k])) {
            return; // IM-40: nothing changed, no event
        }
        await this.commit(capability, wires);
    }

    async clearWiring([localId, endpoint, nodeId]) {
        const capability = this.local(localId); // IM-31
        let wires = new Map();
        if (endpoint) {
            const normal = normalEndpoint(endpoint);
            if (!normal) throw new Refusal(StatusCodes.BadInvalidArgument, 1, `${endpoint} is not opc.tcp://host:port`);
            if (!parseNodeId(nodeId)) throw new Refusal(StatusCodes.BadInvalidArgument, 2, `${nodeId} is not a NodeId`);
            wires = new Map(capability.wires);
            wires.delete(`${normal} ${nodeId}`); // IM-32
        } // else IM-33: all
        if (wires.size !== capability.wires.size) await this.commit(capability, wires); // IM-34
    }

    // IM-42: stored before Good; then listed (IM-13); then announced (IM-38).
    async commit(capability, wires) {
        await this.context.store(this, capability, wires);
        capability.wires = wires;
        this.show(capability);
        this.announce(capability);
    }

    show(capability) {
        for (const [key, object] of capability.objects) {
            if (!capability.wires.has(key) || capability.wires.get(key) !== object.wire) {
                this.addressSpace.deleteNode(object.node);
                capability.objects.delete(key);
            }
        }
        for (const [key, wire] of capability.wires) {
            if (capability.objects.has(key)) continue;
            capability.counter += 1;
            const node = this.namespace.addObject({
                organizedBy: capability.wirings,
                browseName: `Wiring${capability.counter}`,
                nodeId: `s=${capability.wirings.nodeId.value}/${capability.counter}`,
            });
            property(this.namespace, node, "RemoteCapabilityId", DataType.String, wire.capabilityId); // IM-12
            property(this.namespace, node, "RemoteEndpoint", DataType.String, wire.endpoint);
            property(this.namespace, node, "RemoteNodeId", DataType.String, wire.nodeId);
            property(this.namespace, node, "RemoteRole", DataType.String, wire.role);
            capability.objects.set(key, { node, wire });
        }
    }

    announce(capability) {
        const eventType = this.addressSpace.findEventType("GeneralModelChangeEventType");
        const change = new ModelChangeStructureDataType({
            affected: capability.node.nodeId,
            affectedType: resolveNodeId("BaseObjectType"),
            verb: 0x0c, // ReferenceAdded | ReferenceDeleted
        });
        this.addressSpace.rootFolder.objects.server.raiseEvent(eventType, {
            message: { dataType: DataType.LocalizedText, value: { text: `wirings of ${capability.id} changed` } },
            changes: { dataType: DataType.ExtensionObject, arrayType: VariantArrayType.Array, value: [change] },
        });
    }
}

// ------------------------------------------------------------- the two servers

async function startServer(context, name, port, build) {
    const server = new OPCUAServer({
        port,
        hostname: context.host,
        alternateHostname: [context.host],
        resourcePath: "",
        buildInfo: { productName: `wired-node-opcua-${name}` },
        serverCertificateManager: context.serverCertificates,
        securityModes: [MessageSecurityMode.None],
        securityPolicies: [SecurityPolicy.None],
        allowAnonymous: true,
    });
    await server.initialize();
    const actor = new Actor(context, server, name);
    build(actor);
    for (const capability of actor.capabilities.values()) {
        for (const wire of context.saved(name, capability.id)) {
            capability.wires.set(`${wire.normalEndpoint} ${wire.nodeId}`, wire);
        }
        actor.show(capability);
    }
    await server.start();
    return { server, actor, url: `opc.tcp://${context.host}:${server.endpoints[0].port}` };
}

function robot(actor) {
    actor.capability("GripperClient", GRIPPER_TYPE, false);
    actor.wiringEndpoint();
    // A child actor with a capability of its own: the Wiring endpoint above must refuse it.
    const hand = actor.namespace.addObject({ componentOf: actor.node, browseName: "Hand", nodeId: "s=Robot/Hand" });
    const handFolder = folder(actor.namespace, hand, "Capabilities", "s=Robot/Hand/Capabilities", "organizedBy");
    const spare = actor.namespace.addObject({ organizedBy: handFolder, browseName: "SpareGripperClient", nodeId: "s=Robot/Hand/SpareGripperClient" });
    property(actor.namespace, spare, "Id", DataType.String, "SpareGripperClient");
    property(actor.namespace, spare, "Type", DataType.String, GRIPPER_TYPE);
    property(actor.namespace, spare, "Provided", DataType.Boolean, false);
    folder(actor.namespace, spare, "Wirings", "s=Robot/Hand/SpareGripperClient/Wirings");
}

function gripper(actor) {
    const mechanics = actor.namespace.addObject({ componentOf: actor.node, browseName: "Mechanics", nodeId: "s=Gripper/Mechanics" });
    const grip = actor.namespace.addMethod(mechanics, {
        browseName: "Grip",
        nodeId: "s=Gripper/Mechanics/Grip",
        inputArguments: [{ name: "Close", dataType: DataType.Boolean, valueRank: -1 }],
        outputArguments: [],
    });
    let opened = true;
    grip.bindMethod(async (inputs, context) => {
        opened = !inputs[0].value;
        return { statusCode: StatusCodes.Good, outputArguments: [] };
    });
    const openedNode = actor.namespace.addVariable({
        componentOf: mechanics,
        browseName: "Opened",
        nodeId: "s=Gripper/Mechanics/Opened",
        dataType: DataType.Boolean,
        value: { get: () => new Variant({ dataType: DataType.Boolean, value: opened }) },
    });
    actor.capability("GripperServer", GRIPPER_TYPE, true, { maxWirings: 2, implementedBy: [grip, openedNode] });
    actor.wiringEndpoint();
}

async function main() {
    const stateDir = option("--state");
    const host = option("--host", "127.0.0.1");
    fs.mkdirSync(stateDir, { recursive: true });
    const storeFile = path.join(stateDir, "wires.json");
    let stored = fs.existsSync(storeFile) ? JSON.parse(fs.readFileSync(storeFile, "utf8")) : {};
    const pki = (name) => new OPCUACertificateManager({ rootFolder: path.join(stateDir, "pki", name), automaticallyAcceptUnknownCertificate: true });
    const context = {
        host,
        types: loadTypes(option("--types")),
        serverCertificates: pki("server"),
        clientCertificates: pki("client"),
        saved: (actor, id) => (stored[actor] || {})[id] || [],
        async store(actor, capability, wires) {
            const next = JSON.parse(JSON.stringify(stored));
            next[actor.node.browseName.name] = next[actor.node.browseName.name] || {};
            next[actor.node.browseName.name][capability.id] = [...wires.values()];
            const temporary = `${storeFile}.tmp`;
            await fs.promises.writeFile(temporary, JSON.stringify(next));
            await fs.promises.rename(temporary, storeFile);
            stored = next;
        },
    };
    await context.serverCertificates.initialize();
    await context.clientCertificates.initialize();
    let running = [await startServer(context, "Robot", 0, robot), await startServer(context, "Gripper", 0, gripper)];
    const ports = running.map((r) => r.server.endpoints[0].port);
    process.stdout.write(JSON.stringify({ robot: running[0].url, gripper: running[1].url, pid: process.pid }) + "\n");
    let busy = Promise.resolve();
    process.on("SIGUSR2", () => {
        busy = busy.then(async () => {
            await Promise.all(running.map((r) => r.server.shutdown(0)));
            stored = fs.existsSync(storeFile) ? JSON.parse(fs.readFileSync(storeFile, "utf8")) : {};
            running = [await startServer(context, "Robot", ports[0], robot), await startServer(context, "Gripper", ports[1], gripper)];
            process.stdout.write(JSON.stringify({ restarted: true }) + "\n");
        });
    });
    process.on("SIGTERM", () => {
        busy.then(() => Promise.all(running.map((r) => r.server.shutdown(0)))).finally(() => process.exit(0));
    });
}

main().catch((error) => {
    console.error(error);
    process.exit(1);
});
